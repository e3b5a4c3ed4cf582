"""hexplan's built-in plugins (import name ``hexplan_plugins``), loaded through entry points like any other."""
