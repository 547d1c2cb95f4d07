"""TOML configuration: round trips and errors that name the file and the field."""

from __future__ import annotations

import numpy as np
import pytest

from etnav import ConfigError, EventTriggered, Gains, Limits, Periodic
from etnav.config import dump_toml, from_table, load_toml, to_table

OBJECTS = {
    "gains": Gains.from_ratios(3.0, 1.7, 1.3),
    "limits": Limits(0.4, 1.2),
    "event": EventTriggered(alpha=0.3, gamma=7.0, rate_hz=10.0),
    "periodic": Periodic(rate_hz=2.5),
}


def test_round_trip_through_a_file(tmp_path) -> None:
    path = tmp_path / "scenario.toml"
    dump_toml({name: to_table(obj) for name, obj in OBJECTS.items()}, path)
    data = load_toml(path)
    assert set(data) == set(OBJECTS)
    for name, obj in OBJECTS.items():
        back = from_table(type(obj), data[name], where=f"{path} [{name}]")
        assert back == obj, name
        # bit-exact floats (TOML keeps repr precision)
        for k, v in to_table(obj).items():
            if isinstance(v, str):  # a text parameter (the event trigger's tie)
                assert getattr(back, k) == v
            else:
                assert float(getattr(back, k)).hex() == float(v).hex()


def test_round_trip_per_run_arrays(tmp_path) -> None:
    g = Gains(k1=np.array([1.0, 2.5, 1 / 3]), k2=2.0, eta=np.array([0.1, 0.2, 0.3]))
    path = tmp_path / "g.toml"
    dump_toml({"gains": to_table(g)}, path)
    assert "k1 = [" in path.read_text()
    back = from_table(Gains, load_toml(path)["gains"], where="g.toml [gains]")
    assert back == g
    np.testing.assert_array_equal(back.k1, g.k1)


def test_to_table_is_plain_python() -> None:
    t = to_table(EventTriggered(alpha=np.array([0.5, 1.0])))
    assert t == {"alpha": [0.5, 1.0], "gamma": 1.0, "rate_hz": 5.0, "tie": "send"}
    assert all(type(v) in (float, list, str) for v in t.values())


def test_unknown_key_names_file_and_field(tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[gains]\nk1 = 2.0\nk3 = 1.0\n")
    with pytest.raises(ConfigError) as exc:
        from_table(Gains, load_toml(path)["gains"], where=f"{path} [gains]")
    text = str(exc.value)
    assert str(path) in text and "k3" in text and "eta, k1, k2" in text
    assert exc.value.field == f"{path} [gains].k3"


def test_bad_value_names_file_field_value_and_range(tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[trigger]\nalpha = 1.5\n")
    with pytest.raises(ConfigError) as exc:
        from_table(EventTriggered, load_toml(path)["trigger"], where=f"{path} [trigger]")
    text = str(exc.value)
    assert str(path) in text and "alpha" in text and "1.5" in text and "(0, 1]" in text
    assert exc.value.field == "alpha"


def test_wrong_type_value(tmp_path) -> None:
    with pytest.raises(ConfigError) as exc:
        from_table(Limits, {"u1max": "fast"}, where="x.toml [limits]")
    assert "u1max" in str(exc.value) and "x.toml" in str(exc.value)


def test_not_a_table() -> None:
    with pytest.raises(ConfigError) as exc:
        from_table(Gains, 3.0, where="x.toml [gains]")
    assert "x.toml [gains]" in str(exc.value) and "table" in str(exc.value)


@pytest.mark.parametrize("text", ["[gains\nk1 = 2", "k1 = = 2", "[a]\nx = 1\n[a]\nx = 2\n"])
def test_malformed_toml_names_the_file(tmp_path, text: str) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_toml(path)
    assert str(path) in str(exc.value) and "valid TOML" in str(exc.value)


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ConfigError) as exc:
        load_toml(tmp_path / "nope.toml")
    assert "nope.toml" in str(exc.value)
