"""Config and store fuzzing: every config file, mutated one key at a time (deleted, of the wrong type, NaN,
infinite, huge, negative) or broken as text, gives a ConfigError naming the file (and, for a key, the key) or
loads; never another exception. Broken parameter and mission stores are refused with a message, are not
overwritten, and the defaults load. Seeded and bounded."""
from __future__ import annotations

import copy
import math
import random

import pytest
import tomli_w

from configs.autopilot import load_autopilot
from configs.can import load_can_profiles
from configs.control import load_control
from configs.docking import load_docking
from configs.homing import load_homing
from configs.los import load_los
from configs.navigation import load_navigation
from configs.scenario import load_scenario
from configs.schema import CONFIG_DIR, ConfigError, read_toml
from configs.vehicle import load_vehicle

FILES = {
    "autopilot.toml": load_autopilot, "control.toml": load_control, "los.toml": load_los,
    "docking.toml": load_docking, "homing.toml": load_homing, "navigation.toml": load_navigation,
    "vehicles/nps_auv.toml": load_vehicle, "can.toml": load_can_profiles, "scenarios/dock.toml": load_scenario,
}
MUTATIONS = ("delete", "string", "list", "table", "bool", "nan", "inf", "-inf", "huge", "negative", "zero")
PER_FILE = 60  # sampled (key, mutation) pairs per file


def _leaves(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, (*prefix, k))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, v in enumerate(doc):
            yield from _leaves(v, (*prefix, i))
    else:
        yield prefix


def _mutate(doc, path, how):
    node = doc
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if how == "delete":
        if isinstance(node, list):
            node.pop(last)
        else:
            del node[last]
        return
    node[last] = {"string": "x", "list": [1, "a"], "table": {"k": 1}, "bool": True, "nan": math.nan,
                  "inf": math.inf, "-inf": -math.inf, "huge": 1e308, "negative": -1.0, "zero": 0}[how]


@pytest.mark.parametrize("name", sorted(FILES))
def test_every_mutated_key_gives_a_config_error_naming_it_or_loads(tmp_path, name):
    loader = FILES[name]
    original = (CONFIG_DIR / name).read_bytes()
    base = read_toml(CONFIG_DIR / name)
    leaves = [p for p in _leaves(base) if p and p[0] != "extends"]
    rng = random.Random(f"config-fuzz-{name}")
    errors = loaded = 0
    for i in range(PER_FILE):
        path, how = rng.choice(leaves), rng.choice(MUTATIONS)
        doc = copy.deepcopy(base)
        _mutate(doc, path, how)
        target = tmp_path / f"{i}.toml"
        target.write_text(tomli_w.dumps(doc))
        try:
            loader(target)
        except ConfigError as exc:
            errors += 1
            assert exc.path == str(target), exc
            assert exc.key, exc
        else:
            loaded += 1
    assert errors >= PER_FILE // 3, (errors, loaded)  # most mutations are refused ...
    assert (CONFIG_DIR / name).read_bytes() == original  # ... and the config file itself was not touched


@pytest.mark.parametrize("name", sorted(FILES))
def test_broken_text_gives_a_config_error_naming_the_file(tmp_path, name):
    text = (CONFIG_DIR / name).read_bytes()
    rng = random.Random(f"text-fuzz-{name}")
    errors = 0
    for i in range(25):
        b = bytearray(text)
        kind = i % 5
        if kind == 0:
            b = b[: rng.randrange(1, len(b))]  # truncated
        elif kind == 1:
            for _ in range(8):
                b[rng.randrange(len(b))] = rng.randrange(256)  # flipped bytes
        elif kind == 2:
            pos = rng.randrange(len(b))
            b[pos:pos] = b"= = ["  # junk
        elif kind == 3:
            b = bytearray(b"\xff\xfe") + b  # not UTF-8
        else:
            b = b + b  # every key twice
        target = tmp_path / f"{i}.toml"
        target.write_bytes(bytes(b))
        try:
            FILES[name](target)
        except ConfigError as exc:
            assert exc.path == str(target), exc
            errors += 1
        # a mutation that is still valid TOML with valid values (a truncation after a whole table) may load
    assert errors >= 10  # the junk and the non-UTF-8 cases (10 of the 25) never load


def test_broken_parameter_and_mission_stores_are_refused_and_kept(tmp_path):
    """A store that is not JSON, of the wrong shape, with unknown names or non-finite values: the daemon's
    loaders report it and start from the config; the broken file is kept as it was (nothing overwritten)."""
    import argparse

    from autopilot.__main__ import param_store
    from autopilot.gcs.mission_protocol import MissionServer
    from configs.autopilot import DEFAULT_AUTOPILOT

    corpus = [b"", b"{", b"[]", b"null", b'{"parameters": 3}', b'{"parameters": {"NO_SUCH": 1.0}}',
              b'{"parameters": {"LOS_LOOKAHEAD": "x"}}', b'{"parameters": {"LOS_LOOKAHEAD": NaN}}',
              b'{"parameters": {"LOS_LOOKAHEAD": 1e999}}', b"\xff\xfe\x00", b'{"parameters": {"CTL_LAW": 99}}']
    for i, body in enumerate(corpus):
        p = tmp_path / f"params{i}.json"
        p.write_bytes(body)
        store = param_store(argparse.Namespace(config=DEFAULT_AUTOPILOT, params=p, no_state=False, law=None))
        assert store.load_messages, body  # the refusal is reported (and sent as STATUSTEXT by the daemon)
        assert store.value("LOS_LOOKAHEAD") == 20.0  # the config's value
        assert p.read_bytes() == body  # kept for the operator to look at
    for i, body in enumerate([b"", b"{", b"[]", b'{"items": 5}', b'{"items": [{"seq": "a"}]}', b"\x00" * 10]):
        p = tmp_path / f"mission{i}.json"
        p.write_bytes(body)
        ms = MissionServer(p, 36.8, -121.9, 50.0, 20000.0)
        assert ms.plan() == [] and p.read_bytes() == body
        assert ms.counters["store_errors"] >= 1, body
