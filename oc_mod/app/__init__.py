"""The application: the ``oc-mod`` command line, the main job (``reproduce``), the Section IV
comparison, campaigns, figures, provenance and the output folders; the only layer that
chooses a default loop (the damaged GTM) for the user."""

#: What the package offers by name (imported when first asked for: the command line's
#: start-up does not import them).
_EXPORTS = {"SECTION_IV": "oc_mod.app.compare", "compare_laws": "oc_mod.app.compare",
            "summary_markdown": "oc_mod.app.compare", "plot_figure": "oc_mod.app.plotting",
            "plot_tdm_curve": "oc_mod.app.plotting", "plot_weights": "oc_mod.app.plotting",
            "save_figures": "oc_mod.app.plotting", "plot_optimal_front": "oc_mod.app.front_plot"}
_ATTRS = {"compare_laws": "compare"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        import importlib

        # compare_laws is the module compare's compare (a package attribute named as its
        # submodule would be replaced by the module when the submodule is imported)
        value = getattr(importlib.import_module(_EXPORTS[name]), _ATTRS.get(name, name))
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

