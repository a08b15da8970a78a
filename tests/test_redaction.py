"""Secret config fields (pipeline.redaction): writers see REDACTED in place of every non-empty secret."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from pipeline.redaction import REDACTED, SECRET, is_secret, public_options


@dataclass(frozen=True)
class LinkConfig:
    host: str = "10.0.0.2"
    token: str = field(default="", repr=False, metadata=SECRET)


@dataclass(frozen=True)
class BridgeConfig:
    rate: float = 100.0
    token_env: str = "HOAP_TOKEN"
    token: str = field(default="", repr=False, metadata=SECRET)
    link: LinkConfig = field(default_factory=LinkConfig)
    gains: tuple[float, ...] = (1.0, 2.0)


def test_only_marked_fields_are_secret() -> None:
    assert [f.name for f in dataclasses.fields(BridgeConfig) if is_secret(f)] == ["token"]


def test_a_set_secret_is_redacted_and_everything_else_kept() -> None:
    public = public_options(BridgeConfig(token="hunter2"))
    assert public == {"rate": 100.0, "token_env": "HOAP_TOKEN", "token": REDACTED,
                      "link": {"host": "10.0.0.2", "token": ""}, "gains": (1.0, 2.0)}
    assert "hunter2" not in repr(public)


def test_an_empty_secret_stays_empty() -> None:
    assert public_options(BridgeConfig())["token"] == ""


def test_a_secret_in_a_nested_sub_config_is_redacted() -> None:
    public = public_options(BridgeConfig(link=LinkConfig(token="s3cret")))
    assert public["link"] == {"host": "10.0.0.2", "token": REDACTED}
    assert "s3cret" not in repr(public)


def test_the_public_options_do_not_depend_on_the_secret() -> None:
    """So a config hash taken of them does not either."""
    assert public_options(BridgeConfig(token="a")) == public_options(BridgeConfig(token="b"))
    assert public_options(BridgeConfig(token="a")) != public_options(BridgeConfig(token=""))
