"""Build-time helpers of the slipcas documentation (a small local Sphinx extension).

* draws the figures of the conventions page (``docs/figures/make_figures.py``) when the
  build starts, so the PNGs always match the script and are never committed;
* gives every gallery page a title: the examples are plain scripts whose docstring is
  prose, so the page would otherwise have none;
* runs each example headless with its output written to a folder of the build and shows
  the PNGs the example wrote (the examples save their figures themselves);
* treats ``sys.exit(0)`` / ``raise SystemExit(0)`` at the end of an example as success and
  any other exit code as a failing example (sphinx-gallery does not catch ``SystemExit``,
  which would end the whole build).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent  # docs/
FIGURES = HERE / "figures"
EXAMPLE_OUT = HERE / "auto_examples" / "_output"

#: command-line arguments of each example, ``{out}`` = its output folder in the build
EXAMPLE_ARGS: dict[str, list[str]] = {
    "tdslip_deadbeat_table.py": ["--out", "{out}"],
    "adaptive_custom_plant.py": ["{out}/adaptive_custom_plant.png"],
    "identify_hops.py": ["{out}/identify_hops.png"],
}
#: the one-job examples take their figure's path as their only argument
ONE_FIGURE = ("identify_raw_csv", "identify_rosbag", "codegen_host_loop", "fixed_point_continuation",
              "viability_kernel", "basin_of_attraction", "running_gait_kd", "robustness_study",
              "study_dask_cluster", "custom_model")
EXAMPLE_ARGS.update({f"{n}.py": [f"{{out}}/{n}.png"] for n in ONE_FIGURE})

#: page titles of the examples (fallback: the file name in words)
EXAMPLE_TITLES: dict[str, str] = {
    "adaptive_custom_plant": "Adaptive control with your own plant",
    "identify_hops": "Identify k, d, m from vertical hops",
    "tdslip_deadbeat_table": "A deadbeat table: build, save, load, use in a loop",
    "identify_raw_csv": "Identify k, d, m from a raw logger CSV",
    "identify_rosbag": "Identify k, d, m from a ROS 2 bag",
    "codegen_host_loop": "Export C and run the host build in a loop",
    "fixed_point_continuation": "A fixed point, its Floquet multipliers, a continuation",
    "viability_kernel": "A viability kernel",
    "basin_of_attraction": "A basin of attraction",
    "running_gait_kd": "A running log: gait and k, d",
    "robustness_study": "A robustness study",
    "study_dask_cluster": "A study on a Dask LocalCluster",
    "custom_model": "Define and register your own hopper model",
}


def _out_dir(src_file: str) -> Path:
    out = EXAMPLE_OUT / Path(src_file).stem
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    return out


# ---------------------------------------------------------------- sphinx-gallery callables
def example_argv(gallery_conf, script_vars) -> list[str]:
    """``reset_argv``: the example's arguments, pointing its output into the build."""
    src = script_vars["src_file"]
    out = os.path.relpath(_out_dir(src), Path(src).parent)  # examples run in examples/
    return [a.format(out=out) for a in EXAMPLE_ARGS.get(Path(src).name, [])]


def png_scraper(block, block_vars, gallery_conf) -> str:
    """``image_scrapers``: the PNGs the example wrote into its output folder."""
    from sphinx_gallery.scrapers import figure_rst

    out = EXAMPLE_OUT / Path(block_vars["src_file"]).stem
    pngs = sorted(out.glob("*.png")) if out.is_dir() else []
    images = []
    for png, target in zip(pngs, block_vars["image_path_iterator"]):
        shutil.copyfile(png, target)
        images.append(target)
    for png in pngs:  # shown once, at the block that wrote it
        png.unlink()
    return figure_rst(images, gallery_conf["src_dir"])


def close_figures(gallery_conf, fname, when) -> None:
    """``reset_modules``: close every matplotlib figure between examples."""
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


def _patch_system_exit() -> None:
    from sphinx_gallery import gen_rst

    original = gen_rst._exec_once.__call__
    if getattr(original, "_slipcas_patched", False):
        return

    def call(self):
        try:
            original(self)
        except SystemExit as exc:
            if exc.code not in (None, 0):
                raise RuntimeError(f"the example exited with status {exc.code!r}") from None

    call._slipcas_patched = True
    gen_rst._exec_once.__call__ = call


# ---------------------------------------------------------------- sphinx events
def _make_figures(app) -> None:
    script = FIGURES / "make_figures.py"
    pngs = sorted(FIGURES.glob("*.png"))
    stamp = FIGURES / ".stamp"
    if pngs and stamp.exists() and stamp.stat().st_mtime >= script.stat().st_mtime:
        return
    subprocess.run([sys.executable, str(script), str(FIGURES)], check=True,
                   env={**os.environ, "MPLBACKEND": "Agg"})
    stamp.touch()


_HEADING = re.compile(r"^(\S.*)\n([=\-~^\"'`#*+])\2{2,}\s*$", re.MULTILINE)


_THUMB_TITLE = re.compile(r'(:doc:`/auto_examples/(\w+)`\s*\.\. raw:: html\s*<div class="sphx-glr-thumbnail-title">)'
                          r'(.*?)(</div>)', re.DOTALL)
_THUMB_TIP = re.compile(r'tooltip="[^"]*"(>\s*\.\. only:: html\s*\.\. image:: '
                        r'/auto_examples/images/thumb/sphx_glr_(\w+)_thumb)')


def _example_title(stem: str) -> str:
    return EXAMPLE_TITLES.get(stem, stem.replace("_", " ").capitalize())


def _title_examples(app, docname: str, source: list[str]) -> None:
    if docname == "auto_examples/index":  # thumbnails: the page titles, not a cut first line
        text = _THUMB_TITLE.sub(lambda m: m.group(1) + _example_title(m.group(2)) + m.group(4), source[0])
        source[0] = _THUMB_TIP.sub(lambda m: f'tooltip="{_example_title(m.group(2))}"' + m.group(1), text)
        return
    if not docname.startswith("auto_examples/"):
        return
    text = source[0]
    if _HEADING.search(text):
        return
    stem = docname.split("/", 1)[1]
    title = _example_title(stem)
    label = f".. _sphx_glr_auto_examples_{stem}.py:\n"
    heading = f"{title}\n{'=' * len(title)}\n\n``examples/{stem}.py``\n"
    if label in text:
        text = text.replace(label, f"{label}\n{heading}", 1)
    else:
        text = f"{heading}\n{text}"
    source[0] = text


#: the packages whose public names (``__all__``) the API page lists
PACKAGES = ("slipcas", "slipcas.control", "slipcas.identification", "slipcas.analysis", "slipcas.estimation")


def _write_exports(app, config) -> None:
    """``docs/api_exports.inc``: one table per package of its ``__all__``, each name
    linked to the page of the module that defines it."""
    import importlib
    import inspect

    parts = []
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        rows = []
        for name in getattr(pkg, "__all__", []):
            if name.startswith("_"):
                continue
            obj = getattr(pkg, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                rows.append(f"{obj.__module__}.{obj.__qualname__}")
            else:
                rows.append(f"{pkg_name}.{name}")
        title = f"``{pkg_name}``"
        parts.append(f"{title}\n{'~' * len(title)}\n\n``import {pkg_name}`` gives these names "
                     f"(``{pkg_name}.<name>``); each links to the module that defines it.\n\n"
                     ".. autosummary::\n   :nosignatures:\n\n" + "".join(f"   {r}\n" for r in rows))
    (HERE / "api_exports.inc").write_text("\n".join(parts))


def _stub_main_modules() -> None:
    """Importing ``slipcas/__main__.py`` runs the command line (it has no
    ``if __name__ == "__main__"`` guard); autosummary imports every submodule it lists, so
    it gets an empty stand-in (``__main__`` modules are not documented anyway)."""
    import types

    sys.modules.setdefault("slipcas.__main__", types.ModuleType("slipcas.__main__"))


def _fix_docstrings(app, what, name, obj, options, lines) -> None:
    """Work around docstrings that are not valid reST (listed in the docs report)."""
    if what == "module" and name == "slipcas.codegen":
        # the table of exported functions is an aligned two-column list: show it verbatim
        for i, line in enumerate(lines):
            if line.startswith("The exported functions"):
                lines[i] = line + ":" if not line.endswith("::") else line
                lines[i + 1:] = ["", *("    " + t if t.strip() else "" for t in lines[i + 1:])]
                break


def _cache_numpydoc_template() -> None:
    """numpydoc builds a new jinja environment and compiles its docstring template for
    every docstring (``numpydoc.docscrape_sphinx.get_doc_object``): about 10 ms each, most
    of this site's build time. Compile it once per builder instead; same output."""
    import numpydoc.numpydoc as nd
    from numpydoc import docscrape_sphinx as ds

    if getattr(nd.get_doc_object, "_slipcas_cached", False):
        return
    templates: dict[int, object] = {}

    def get_doc_object(obj, what=None, doc=None, config=None, builder=None):
        config = {} if config is None else config
        key = id(builder)
        if key not in templates:
            holder: dict = {}
            ds.get_doc_object(None, what="object", doc="", config=holder, builder=builder)
            templates[key] = holder["template"]
        config["template"] = templates[key]
        return ds.get_doc_object_orig(obj, what=what, doc=doc, config=config, class_doc=ds.SphinxClassDoc,
                                      func_doc=ds.SphinxFunctionDoc, obj_doc=ds.SphinxObjDoc)

    get_doc_object._slipcas_cached = True
    nd.get_doc_object = get_doc_object


def setup(app):
    _patch_system_exit()
    _cache_numpydoc_template()
    _stub_main_modules()
    app.connect("config-inited", _write_exports)
    app.connect("builder-inited", _make_figures)
    app.connect("source-read", _title_examples)
    app.connect("autodoc-process-docstring", _fix_docstrings)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
