"""Sphinx extension: the pages' generated parts (the scenario file reference, the measured
tables), rendered at build time from their one source."""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import re
import sys
import types

from docutils import nodes
from sphinx.ext.napoleon import docstring as napoleon_docstring
from sphinx.util.docutils import SphinxDirective


def _inline_attribute_without_type(self):
    """napoleon reads ``TEXT: more`` in an attribute's docstring as ``TYPE: description``;
    wmr's ``#:`` comments put the unit in brackets and then a colon (``Largest file read
    [bytes]: ...``) and give types as annotations, so the whole comment is the description."""
    lines = [*self._dedent(self._consume_to_end())]
    return "", self.__class__(lines, self._config).lines()


napoleon_docstring.GoogleDocstring._consume_inline_attribute = _inline_attribute_without_type


# -- references by the name Python sees ------------------------------------------------------
# A docstring names an object as its own module sees it: `render_run` in wmr.render (re-exported
# there from wmr.render.video), `wmr.model.RobotSpec` (defined in wmr.model.robot). The API
# reference documents each object once, where it is defined (autodoc's ignore-module-all), so
# such a name is resolved here by importing it and looking up the object's defining module.


# cached: the ~4,000 references of a build name the same few hundred objects and modules, and
# each lookup below imports, reads a source or parses it (uncached, a third of the build's time)
@functools.lru_cache(maxsize=None)
def _import_dotted(name: str):
    """The object ``name`` denotes (``pkg.mod.Class.attr``), or None."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        except Exception:  # a module that fails on import is autodoc's warning, not ours
            return None
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _candidates(target: str, modname: str | None, clsname: str | None) -> list[str]:
    """Where Python would find ``target`` from the referring module (and class), innermost
    first, then up its packages, then as an absolute name."""
    out = []
    if modname:
        parts = modname.split(".")
        if clsname:
            out.append(f"{modname}.{clsname}.{target}")
        for i in range(len(parts), 0, -1):
            out.append(".".join(parts[:i]) + "." + target)
    out.append(target)
    return out


def _documented_name(obj, objects: dict, suffix: str) -> str | None:
    """The documented full name of ``obj``: its defining module and qualified name, or (a
    constant, which knows no module) the one documented object ending in ``.suffix`` that is
    the same object."""
    mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(obj, types.ModuleType):
        return obj.__name__ if obj.__name__ in objects else None
    if isinstance(mod, str) and isinstance(qual, str) and f"{mod}.{qual}" in objects:
        return f"{mod}.{qual}"
    last = suffix.rsplit(".", 1)[-1]
    same = [n for n in objects if n.rsplit(".", 1)[-1] == last and _import_dotted(n) is obj]
    return same[0] if len(same) == 1 else None


@functools.lru_cache(maxsize=None)  # as _import_dotted
def _instance_attribute(cls_name: str, attr: str) -> bool:
    """True if the class ``cls_name`` sets ``self.<attr>`` in its source (an attribute of its
    instances, which autodoc cannot list)."""
    cls = _import_dotted(cls_name)
    if not isinstance(cls, type):
        return False
    pattern = re.compile(rf"\bself\.{re.escape(attr)}\s*(:[^=]*)?=")
    for klass in cls.__mro__:  # set by the class or one of wmr's bases
        if not klass.__module__.startswith("wmr"):
            continue
        try:
            if pattern.search(inspect.getsource(klass)):
                return True
        except (OSError, TypeError):
            continue
    return False


@functools.lru_cache(maxsize=None)  # as _import_dotted
def _module_aliases(modname: str) -> dict[str, str]:
    """``{alias: dotted name}`` of a module's imports, those under ``if TYPE_CHECKING:`` too
    (``from wmr import scenario as S`` -> ``{"S": "wmr.scenario"}``): a type hint names a
    type by such an alias, which the module may not hold at run time."""
    mod = sys.modules.get(modname)
    try:
        tree = ast.parse(inspect.getsource(mod))
    except (OSError, TypeError, SyntaxError):
        return {}
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update({a.asname: a.name for a in node.names if a.asname})
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.update({a.asname or a.name: f"{node.module}.{a.name}" for a in node.names})
    return out


def _resolve_by_import(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    objects, modules = domain.objects, domain.modules
    documented = {**objects, **modules}
    if str(node.source or "").endswith("<autosummary>"):
        # a one-line summary in a package's table of its modules, read in the package's
        # context: the same reference is checked, in its own module, on that module's page
        return contnode
    modname = node.get("py:module")
    if not modname and node["refdoc"].startswith("api/"):  # a type hint: the page's module
        modname = node["refdoc"][4:]
    clsname = node.get("py:class")

    def link(name: str):
        from sphinx.util.nodes import make_refnode

        entry = objects[name] if name in objects else modules[name]
        anchor = name if name in objects else f"module-{name}"
        return make_refnode(app.builder, node["refdoc"], entry.docname, anchor, contnode, name)

    head, _, rest = target.partition(".")
    alias = _module_aliases(modname).get(head) if modname else None
    cands = _candidates(target, modname, clsname)
    if alias:
        cands.append(f"{alias}.{rest}" if rest else alias)
    for cand in cands:
        obj = _import_dotted(cand)
        if obj is None:
            continue
        name = _documented_name(obj, documented, cand)
        if name is not None:
            return link(name)
        # a real wmr object with no page of its own (a private helper, or a constant whose
        # value is an instance, which autodoc takes for an import): the name stays, unlinked.
        return contnode if cand.startswith("wmr.") else None
    # Sphinx's own search for ".name": the one documented object whose name ends in it
    same = [n for n in documented if n.endswith("." + target)]
    if len(same) == 1:
        return link(same[0])
    # an attribute that the instances of the referring class (or the named one) set
    own = f"{modname}.{clsname}" if clsname and modname else None
    if node["reftype"] == "attr" and "." not in target and own and _instance_attribute(own, target):
        return contnode
    if node["reftype"] == "attr" and "." in target and modname:
        cls, attr = target.rsplit(".", 1)
        if any(_instance_attribute(c, attr) for c in _candidates(cls, modname, None)):
            return contnode
    return None


def _drop_foreign_docstring(app, what, name, obj, options, lines):
    """A method wmr overrides without a docstring of its own (``WmrEnv.step``) would show
    its base class's, from Gymnasium or dm_env, written for their docs (their markup warns
    here) and not about wmr's method: it shows none instead. wmr's own bases' are kept."""
    if what not in ("method", "property", "attribute") or "." not in name:
        return
    owner = _import_dotted(name.rsplit(".", 1)[0])
    attr = name.rsplit(".", 1)[1]
    if not isinstance(owner, type):
        return
    for klass in owner.__mro__:
        member = klass.__dict__.get(attr)
        if member is not None and getattr(member, "__doc__", None):
            if not klass.__module__.startswith("wmr"):
                lines[:] = []
            return


class _Markdown(SphinxDirective):
    """A directive whose content is Markdown made by :meth:`markdown`, parsed as the page's
    own (MyST): its roles and links are checked like the page's."""

    def markdown(self) -> str:
        raise NotImplementedError

    def run(self):
        from docutils.statemachine import StringList

        node = nodes.container()
        text = StringList(self.markdown().splitlines(), source=self.get_source_info()[0])
        self.state.nested_parse(text, self.content_offset, node, match_titles=True)
        return node.children


class ScenarioReference(_Markdown):
    """``{wmr-scenario-reference}``: :func:`wmr.scenario.reference.markdown`."""

    def markdown(self) -> str:
        from wmr.scenario import reference as scenario_reference

        return scenario_reference.markdown()


class BenchTable(_Markdown):
    """``{wmr-bench} FILE``: a ``wmr bench --json`` file of docs/data/ as tables."""

    required_arguments = 1

    def markdown(self) -> str:
        import wmr_tables

        self.env.note_dependency(str(wmr_tables.DATA / self.arguments[0]))
        return wmr_tables.bench_markdown(wmr_tables.load(self.arguments[0]))


class ReproduceTable(_Markdown):
    """``{wmr-reproduce} metrics|plants``: a table of docs/data/reproduce.json
    (scripts/docs_data.py)."""

    required_arguments = 1

    def markdown(self) -> str:
        import wmr_tables

        self.env.note_dependency(str(wmr_tables.DATA / "reproduce.json"))
        return wmr_tables.reproduce_markdown(wmr_tables.load("reproduce.json"), self.arguments[0])


def number_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    """``{wmr-num}`SOURCE:key.path|SPEC```: one number of docs/data/SOURCE.json in the text
    (:func:`wmr_tables.number_text`); a reference to no number is a build error."""
    import wmr_tables

    try:
        shown = wmr_tables.number_text(text)
    except (KeyError, ValueError, TypeError) as exc:
        msg = inliner.reporter.error(f"{name}: {exc}", line=lineno)
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    env = inliner.document.settings.env
    env.note_dependency(str(wmr_tables.DATA / (text.partition(":")[0] + ".json")))
    return [nodes.Text(shown)], []


def setup(app):
    app.add_directive("wmr-scenario-reference", ScenarioReference)
    app.add_directive("wmr-bench", BenchTable)
    app.add_directive("wmr-reproduce", ReproduceTable)
    app.add_role("wmr-num", number_role)
    app.connect("missing-reference", _resolve_by_import)
    app.connect("autodoc-process-docstring", _drop_foreign_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
