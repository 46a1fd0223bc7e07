"""mutmut hooks for ``make mutate`` (tests/mutate.py copies this file to the copy's
``mutmut_config.py``): each mutated file runs only the tests that exercise it, fastest first,
stopping at the first failure. Docs: docs/testing.md, "Mutation score"."""

import os
import zlib

PYTEST = ".venv/bin/python -m pytest -x -q -p no:randomly -p no:cacheprovider --no-header"

TIMEOUT = 300

# file -> the test files that exercise it (the ones that can kill its mutants)
TESTS = {
    # the link: fixed bytes from the spec first, then the property tests
    "tools/pawlink/decoder.py": "tests/test_protocol_golden.py tests/test_protocol.py",
    "board/lib/protocol.py": "tests/test_protocol_golden.py tests/test_protocol.py",
    "board/lib/link.py": "tests/test_protocol_golden.py tests/test_protocol.py",
    # terrain: TFLM on librosa features (one profile) and the near-silence runs
    "board/lib/terrain.py": "tests/test_fw_terrain.py tests/test_fw_mfcc_spare.py",
    "board/lib/detector.py": "tests/test_fw_detector.py tests/test_micropython_subset.py",
    "board/lib/mfcc.py": "tests/test_fw_mfcc.py tests/test_micropython_subset.py "
                         "tests/test_fw_terrain.py",
    "board/lib/audio_ring.py": "tests/test_fw_audio_ring_views.py tests/test_fw_audio_callback.py "
                               "tests/test_fw_mfcc.py tests/test_fw_terrain.py "
                               "tests/test_fw_collector.py",
    # faults: the fault set itself; the loop's runs are app.py's (and fail while app.py is being
    # rewritten: mutate.py leaves a file out whose tests fail unmutated)
    "board/lib/faults.py": "tests/test_fw_faults.py tests/test_fw_config.py",
    "board/lib/force.py": "tests/test_fw_force.py tests/test_fw_reference.py",
    "board/lib/paw_config.py": "tests/test_fw_config_fields.py tests/test_fw_config.py "
                              "tests/test_micropython_subset.py",
    "board/lib/sidecar.py": "tests/test_fw_sidecar_fields.py tests/test_fw_config.py "
                           "tests/test_emu_inference.py",
    "board/lib/backend.py": "tests/test_fw_backend.py tests/test_emu_inference.py "
                           "tests/test_fw_force.py",
    # the loop (app.py): its own short whole-firmware runs (guards, requests, modes, tasks off,
    # the watchdog restart); its parts alone, on the board's Faults, Link, ring and detector;
    # the microphone also by release (block size, first block); the loader also with the
    # sidecar and model faults of the loop's runs
    "board/lib/app.py": "tests/test_fw_app.py",
    "board/lib/tasks.py": "tests/test_fw_app_parts.py",
    "board/lib/status.py": "tests/test_fw_app_parts.py",
    "board/lib/camera.py": "tests/test_fw_app_parts.py",
    "board/lib/idle.py": "tests/test_fw_app_parts.py",
    "board/lib/microphone.py": "tests/test_fw_app_parts.py tests/test_fw_audio_callback.py",
    "board/lib/loader.py": "tests/test_fw_app_parts.py tests/test_fw_loop.py",
    "board/lib/collect.py": "tests/test_fw_collector.py tests/test_fw_collect.py",
    # the emulator's core shims (configured; not in the default run: see docs/testing.md)
    "host_emulator/runtime.py": "tests/test_emu_core.py tests/test_emu_sensor.py",
    "host_emulator/openmv/sensor.py": "tests/test_emu_sensor.py tests/test_fw_loop.py",
    "host_emulator/openmv/audio.py": "tests/test_fw_audio_callback.py tests/test_emu_core.py",
    "host_emulator/openmv/utime.py": "tests/test_emu_core.py tests/test_emu_fidelity.py",
    "host_emulator/openmv/micropython.py": "tests/test_emu_core.py",
}

# narrower selections where a whole file would be slow (one profile of a long run)
SELECT = {
    "board/lib/terrain.py": "-k 'not 4.6 and not 5.0'",
    "board/lib/audio_ring.py": "-k 'not 4.6'",
    "board/lib/force.py": "-k 'not 5.0'",      # 4.4 (x_size) and 4.6 (x_scale)
    # the MicroPython-vs-CPython MFCC check is mfcc.py's, not the configuration's
    "board/lib/paw_config.py": "-k 'not mfcc'",
    "board/lib/loader.py": "-k 'app_parts or missing_force or corrupt_force'",
    # each part's own tests of test_fw_app_parts.py (and the microphone's by release)
    "board/lib/camera.py": "-k 'camera or settl or buffered or capture or snapshot'",
    "board/lib/idle.py": "-k 'idle or fit or heap'",
    "board/lib/microphone.py": "-k 'microphone or overwrote or impact or pending or callback'",
    "board/lib/status.py": "-k 'status or hello or watchdog or reset_cause'",
    "board/lib/tasks.py": "-k 'task or short'",
}


def command(filename):
    """The shell command that tests a mutant of ``filename`` (non-zero exit: killed)."""
    tests = TESTS.get(filename)
    if tests is None:
        return None
    # mutmut counts only exit status 1 as "tests failed": a collection error (2) would pass.
    # A mutant that loops forever is killed after TIMEOUT s (mutmut's own limit is 10 x the
    # baseline run, which on a loaded machine is most of an hour).
    return "sh -c \"timeout %d %s %s %s || exit 1\"" % (TIMEOUT, PYTEST, SELECT.get(filename, ""),
                                                      tests)


def sampled(filename, line, index, every):
    """True for the deterministic 1-in-``every`` sample of mutants a bounded run tests."""
    key = ("%s\0%s\0%d" % (filename, line, index)).encode()
    return every <= 1 or zlib.crc32(key) % every == 0


def sample_rate(spec, filename):
    """N of a 1-in-N sample from ``spec``: "N" or "N,file=M,..." (M for that file)."""
    parts = spec.split(",")
    for part in parts[1:]:
        name, _, every = part.partition("=")
        if name.strip() == filename:
            return int(every)
    return int(parts[0])


def pre_mutation(context):
    cmd = command(context.filename)
    every = sample_rate(os.environ.get("PAW_MUTATE_SAMPLE", "1"), context.filename)
    mid = context.mutation_id
    if cmd is None or not sampled(context.filename, mid.line, mid.index, every):
        context.skip = True
    else:
        context.config.test_command = cmd
