# (placeholder: filled by the module's work)
