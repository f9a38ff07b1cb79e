"""File input and output: atomic writes, bounded reading of untrusted archives and JSON.

Every file robodyn writes goes through :mod:`robodyn.io.atomic`; every ``.npz`` and JSON
document it reads from a user goes through :mod:`robodyn.io.npz` and :mod:`robodyn.io.meta`,
which check sizes, types and depth before anything large is allocated.
"""
