"""The application: the ``oc-mod`` command line, the main job (``reproduce``), the Section IV
comparison, campaigns, figures, provenance and the output folders; the only layer that
chooses a default loop (the damaged GTM) for the user."""
