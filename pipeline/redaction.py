"""Secret config fields: a plugin marks a field ``metadata=SECRET`` and no writer ever sees its value.

The writers of a run (``config.toml``, the ``options`` and ``config_hash`` in ``meta.json``, and so the
report built from them) take a plugin config through :func:`public_options`, which puts :data:`REDACTED` in
place of every non-empty secret (an empty one stays empty). The hash therefore does not depend on the secret
either (a hash of a short secret is as good as the secret to an offline guess). A plugin whose config is
read back with the marker in it should refuse it with a pointer to the environment variable it reads.

::

    @dataclass(frozen=True)
    class MyConfig:
        token_env: str = "MY_TOKEN"
        token: str = field(default="", repr=False, metadata=SECRET)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

SECRET: Mapping[str, Any] = {"secret": True}
"""Field metadata that marks a config field as a secret."""
REDACTED = "<redacted>"


def is_secret(f: dataclasses.Field[Any]) -> bool:
    return bool(f.metadata.get("secret"))


def public_options(options: Any) -> dict[str, Any]:
    """``dataclasses.asdict(options)`` with each non-empty secret field replaced by :data:`REDACTED`, in nested
    sub-configs (dataclass fields, a TOML sub-table each) as well."""
    out = dataclasses.asdict(options)
    for f in dataclasses.fields(options):
        value = getattr(options, f.name)
        if is_secret(f) and out.get(f.name):
            out[f.name] = REDACTED
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            out[f.name] = public_options(value)
    return out
