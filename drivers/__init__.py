"""The hardware line (docs/architecture.md): the Backend protocol and the bodies behind it.

Importing this package imports no simulator and no servo SDK; a backend's module
is imported only when that backend is opened by name (see ``drivers.registry``).
"""
