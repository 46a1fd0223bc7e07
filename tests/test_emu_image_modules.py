"""The ``image`` shim is one module of names over private modules of one concern each
(docs/emulator.md, "For shim writers"): the private modules never import ``image`` (the
dependency points one way), and ``image`` offers board code's names plus a known set of
host-only helpers, so nothing moved out leaks a new public name."""
import ast
import types
from pathlib import Path

from host_emulator.openmv import _surface, image

OPENMV = Path(image.__file__).resolve().parent
# not module names on the board: host helpers, and the classes of the objects methods return
HOST_ONLY = {"FrameBuffer", "check_roi", "draw", "framebuffer", "gray_to_rgb565", "image_size",
             "model_input_pixels", "pixels", "resample", "rgb565_to_gray", "source_pixels",
             "histogram", "percentile_result", "statistics_result"}


def imports(path):
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out |= {node.module} | {"%s.%s" % (node.module, a.name) for a in node.names}
    return out


def test_no_private_module_imports_the_image_module():
    bad = [p.name for p in sorted(OPENMV.glob("_*.py"))
           if "host_emulator.openmv.image" in imports(p)]
    assert not bad, "import image (a cycle): %s" % ", ".join(bad)


def test_image_offers_the_release_names_and_the_host_helpers_only():
    release = set()
    for profile in ("4.4", "4.6", "5.0"):
        release |= set(_surface.module_names(profile, "image"))
    public = {name for name, value in vars(image).items()
              if not name.startswith("_") and not isinstance(value, types.ModuleType)}
    assert public - release - HOST_ONLY == set()
    assert HOST_ONLY <= public


def test_methods_written_elsewhere_are_named_as_image_methods():
    for name in ("mean", "draw_line", "difference", "to_ndarray", "__len__", "save"):
        fn = vars(image.Image)[name]
        fn = getattr(fn, "fn", fn)                      # a release-restricted method
        assert fn.__qualname__ == "Image." + name
