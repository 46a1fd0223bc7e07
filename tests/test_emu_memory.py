"""The emulator's memory models per profile (host_emulator/runtime.py: HeapModel,
FrameBufferModel) and where ``ml.Model`` puts a model on each release.

Sources: py/gc.c (gc_setup_area, gc_alloc: one area per allocation) of MicroPython 1.19-1.27;
src/omv/boards/NICLAV/omv_boardconfig.h@v4.4.2 (OMV_HEAP_SIZE 183K, FB 400K, fb_alloc 100K),
src/omv/boards/ARDUINO_NICLA_VISION/omv_boardconfig.h@v4.6.20 (GC blocks 32K + 63K + 276K, FB
400K, fb_alloc 76K), boards/ARDUINO_NICLA_VISION/board_config.h@v5.0.0 (GC blocks 30K + 63K +
276K, OMV_UMA_BLOCK0_SIZE 476K), modules/py_ml.c@v5.0.0 (weights: m_malloc_maybe, then
uma_malign), src/omv/imlib/framebuffer.c@v4.4.2 / @v4.6.20, lib/imlib/framebuffer.c@v5.0.0.
"""
from pathlib import Path

import pytest

from host_emulator import profiles, runtime
from host_emulator.openmv import ml

REPO = Path(__file__).resolve().parents[1]
#: the pixel model (99,256 B; models/force.* is the tile-flow model since 0fd88c8): these tests
#: are about where a model of its size lands
FORCE = str(REPO / "models" / "pixels" / "force.tflite")
KIB = 1024


@pytest.fixture
def device():
    previous = runtime.device()
    made = []

    def make(profile):
        dev = runtime.set_device(runtime.Device(profile))
        made.append(dev)
        return dev

    yield make
    runtime.set_device(previous)


@pytest.fixture
def big_model(tmp_path):
    """A valid model of 299,256 bytes (the pixel force model with 200,000 bytes after its
    flatbuffer): larger than the 276K heap area of 4.6 and 5.0."""
    path = tmp_path / "big.tflite"
    path.write_bytes(Path(FORCE).read_bytes() + bytes(200_000))
    return str(path)


# --- the GC heap -------------------------------------------------------------------------
@pytest.mark.parametrize("name, pools", [
    ("4.4", (183_040,)),
    ("4.6", (32_000, 62_976, 276_096)),
    ("5.0", (29_952, 62_976, 276_096)),
])
def test_heap_areas_of_each_release(device, name, pools):
    # gc_init on block 0, gc_add (a 32-byte mp_state_mem_area_t first) on the others
    dev = device(name)
    assert dev.heap.pools == pools
    assert dev.heap.capacity == sum(pools)
    assert dev.heap.blocks == profiles.get(name).heap_blocks


@pytest.mark.parametrize("name", ["4.6", "5.0"])
def test_an_allocation_must_fit_one_area_not_the_sum(device, name):
    dev = device(name)
    largest = max(dev.heap.pools)
    assert dev.heap.mem_free() > largest + 40 * KIB        # the sum would take it
    with pytest.raises(MemoryError, match="^memory allocation failed, allocating %d bytes$"
                       % (largest + 16)):
        dev.heap.alloc(largest + 16, "too big")
    dev.heap.alloc(largest, "fills the 276K area")       # exactly the area fits


def test_a_split_heap_fragments_across_its_areas(device):
    dev = device("5.0")
    dev.heap.alloc(200 * KIB, "big buffer")                # only the 276K area can hold it
    assert dev.heap.area_free()[2] == 276_096 - 200 * KIB
    free = dev.heap.mem_free()
    assert free > 80 * KIB and dev.heap.largest_free() < 80 * KIB
    with pytest.raises(MemoryError, match="allocating 81920 bytes"):
        dev.heap.alloc(80 * KIB, "next")


def test_freed_spans_merge_again(device):
    dev = device("4.6")
    tokens = [dev.heap.alloc(60 * KIB, "chunk %d" % i) for i in range(5)]   # 1 + 4 areas
    assert dev.heap.largest_free() < 60 * KIB
    for t in tokens:
        dev.heap.free(t)
    assert dev.heap.largest_free() == 276_096


def test_one_area_on_44_takes_what_the_split_heap_cannot(device):
    dev = device("4.4")
    dev.heap.alloc(160 * KIB, "fits the one 183K area")
    with pytest.raises(MemoryError):
        device("4.6").heap.alloc(280 * KIB, "no 280K area on the split heap")


# --- frame buffer, fb_alloc and the v5.0 pool --------------------------------------------
@pytest.mark.parametrize("name, region, text", [
    ("4.4", 500 * KIB, "^Out of fast Frame Buffer Stack Memory! Please reduce"),
    ("4.6", 476 * KIB, "^Out of fast frame buffer stack memory$"),
    ("5.0", 476 * KIB - 3196, "^Out of memory$"),
])
def test_scratch_memory_region_and_error_of_each_release(device, name, region, text):
    dev = device(name)
    assert dev.fb.region() == region
    dev.fb.set_frame(240 * 160)
    assert dev.fb.capacity() == region - (32 + 240 * 160)      # vbuffer_t + the frame
    with pytest.raises(MemoryError, match=text):
        dev.fb.alloc(dev.fb.capacity() + 1, "too much")


def test_three_hqvga_buffers_take_their_share(device):
    for name in profiles.NAMES:
        fb = device(name).fb
        assert fb.set_buffers(3, 240 * 160 * 2) == 3
        queue = 2 * (12 + 4 * 4) if fb.pool_bytes else 0        # v5.0: queues in the block
        assert fb.frames() == 3 * (240 * 160 * 2 + 32) + queue


def test_automatic_buffer_count_after_models_on_the_fb(device):
    # 104 kB of models loaded to the frame buffer first, as the firmware does: v4.4.2 keeps
    # the buffers to half of what is free (2), v4.6.20 takes as many as fit, up to 3
    counts = {}
    for name in ("4.4", "4.6"):
        fb = device(name).fb
        fb.alloc(104_052, "models", permanent=True)
        counts[name] = fb.set_buffers(-1, 240 * 160 * 2)
    assert counts == {"4.4": 2, "4.6": 3}


def test_pool_buffers_shrink_when_a_model_fills_the_pool(device, big_model):
    dev = device("5.0")
    model = ml.Model(big_model)                          # weights: into the pool (below)
    assert dev.fb.set_buffers(-1, 240 * 160 * 2) == 2   # 3 no longer fit beside it
    assert dev.fb.used() == model.len


# --- where ml.Model puts the weights ------------------------------------------------------
def test_force_model_on_50_lands_on_the_gc_heap(device):
    # the old assumption "ml models load to the frame buffer, off the heap" (4.5.6-4.8.x)
    # does not hold on v5.0.0: Model(path) has no load_to_fb
    dev = device("5.0")
    heap, fb = dev.heap.used, dev.fb.used()
    model = ml.Model(FORCE)
    weights = -(-(-(-model.len // 32) * 32 + 31) // 16) * 16
    assert model.len == 99_256
    assert dev.fb.used() == fb
    assert dev.heap.used - heap == weights + -(-model.ram // 16) * 16 + 4080 + 256 + 16
    assert ("ml model" in what for _, what in dev.heap.largest(3))


def test_force_model_on_46_with_load_to_fb_stays_off_the_heap(device):
    dev = device("4.6")
    heap = dev.heap.used
    model = ml.Model(FORCE, load_to_fb=True)
    assert dev.fb.used() == model.len
    assert dev.heap.used - heap < 20 * KIB               # the arena and the resolver only


def test_model_larger_than_the_heap_area_goes_to_the_pool_on_50(device, big_model):
    dev = device("5.0")
    heap = dev.heap.used
    model = ml.Model(big_model)
    assert model.len > max(dev.heap.pools)
    assert dev.fb.used() == model.len                      # uma_malign(UMA_PERSIST)
    assert dev.heap.used - heap < 20 * KIB


def test_model_larger_than_heap_area_and_pool_room_raises_on_50(device, big_model):
    dev = device("5.0")
    dev.fb.set_buffers(3, 240 * 160 * 2)                   # 225 kB of the pool
    with pytest.raises(MemoryError, match="^Out of memory$"):
        ml.Model(big_model)


def test_model_larger_than_the_heap_area_raises_on_46(device, big_model):
    device("4.6")
    with pytest.raises(MemoryError, match="^memory allocation failed, allocating 299295 bytes$"):
        ml.Model(big_model)                                # xalloc: no fallback


def test_arena_needs_one_free_span_of_its_size(device):
    # ml_backend_init_model sizes its trial arena by gc_info's max_free: with no span as
    # large as the arena, AllocateTensors fails ("Failed to allocate tensors")
    dev = device("4.6")
    spans = []
    while dev.heap.largest_free() > 8 * KIB:
        spans.append(dev.heap.alloc(dev.heap.largest_free() - 8 * KIB, "filler"))
    with pytest.raises(ValueError, match="^Failed to allocate tensors$"):
        ml.Model(FORCE, load_to_fb=True)
