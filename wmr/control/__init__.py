"""The controllers: the paper's (eq. 22 and its saturation-aware variant), the
observers and tracking laws, and the registries that load them and users' plug-ins."""
