"""The codec's two validators agree: the compiled jsonschema-rs validator, which accepts a parsed payload on
decode's fast path, accepts nothing that jsonschema refuses, and refuses nothing it accepts.

Every payload kind starts from a real payload (a sensor bundle and a snapshot of the world, the arena config,
a learner's state, events, gripper commands); a seeded mutator then changes it 1-3 times (a value replaced by
any JSON value, including integers beyond 64 bits; a value nudged to and past its bounds; a key or an item
removed; a key added), and both validators judge the parsed result.
"""
from __future__ import annotations

import copy
import json
import random

import pytest

from msgs_json import codec
from tiers import fuzz_examples

jsonschema_rs = pytest.importorskip("jsonschema_rs", reason="the fast path needs jsonschema-rs")
N = 400  # mutated payloads per kind (a quarter in the fast loop)
WORDS = ["", "open", "close", "up", "down", "puck", "A_dov", "mataric97_social", "x"]
EDGES = [0, -1, 1, 0.5, -1e-9, 1.0, 2.0, 255, 256, 2**31, 2**63, 2**64, 2**70]


def _examples() -> dict[str, list]:
    from learner_nodes.social import SocialLearner
    from msgs_json.arena import load_config
    from sim_bridge.world import World
    w = World(None, n_robots=2, seed=0)
    for _ in range(30):
        tick = w.step()
    return {"sensors": [dict(tick.sensors[1], deliveries={"position": 1, "radio": 0, "ir": 0, "reinforcement": 0})],
            "world_snapshot": [w.snapshot()], "arena_config": [load_config(None)],
            "learner_state": [SocialLearner(1).state_dict(0.0)],
            "gripper_command": [{"grip": "open"}, {"grip": "close", "lift": "up"}],
            "experiment_event": [{"stamp": 1.5, "robot": 1, "event": "rule_learned", "reinforcement": -5}]}


EXAMPLES = _examples()


def _any_value(rng: random.Random, depth: int = 0):
    r = rng.random()
    if depth < 2 and r < 0.15:
        return [_any_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if depth < 2 and r < 0.3:
        return {rng.choice(WORDS): _any_value(rng, depth + 1) for _ in range(rng.randrange(3))}
    return rng.choice([None, True, False, rng.choice(EDGES), rng.uniform(-10, 10), rng.randrange(-2**70, 2**70),
                       rng.choice(WORDS)])


def _nudged(v, rng: random.Random):
    """A value of the same kind, often at or past a bound: exercises minimum, maximum, enum, type, item counts."""
    if isinstance(v, bool) or v is None:
        return rng.choice([True, False, None, 0, 1])
    if isinstance(v, (int, float)):
        span = 2.0 * abs(float(v)) + 1
        return rng.choice([rng.choice(EDGES), rng.uniform(-span, span), float(v), -v])
    if isinstance(v, str):
        return rng.choice(WORDS + [v + "x", v.upper()])
    if isinstance(v, list) and v:
        return v[:-1] if rng.random() < 0.5 else v + [copy.deepcopy(v[-1])]
    return _any_value(rng)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def mutated(obj, rng: random.Random):
    obj = copy.deepcopy(obj)
    for _ in range(rng.randint(1, 3)):
        path = rng.choice(list(_paths(obj)))
        op = rng.choice(["replace", "nudge", "nudge", "remove", "add"])
        if not path:
            obj = _any_value(rng) if op == "replace" else obj
            continue
        parent = obj
        for p in path[:-1]:
            parent = parent[p]
        last = path[-1]
        if op == "nudge":
            parent[last] = _nudged(parent[last], rng)
        elif op == "replace":
            parent[last] = _any_value(rng)
        elif op == "remove":
            del parent[last]
        elif isinstance(parent, dict):
            parent[rng.choice(WORDS) + str(rng.randrange(9))] = _any_value(rng)
        else:
            parent.append(_any_value(rng))
    return json.loads(json.dumps(obj))  # what a decode would see


def verdicts(kind: str, fast, n: int, seed: int = 0) -> dict:
    """Both validators' verdicts on ``n`` mutated payloads of ``kind``: counts, and the first disagreement of each
    direction (None if none)."""
    rng = random.Random(seed)
    slow = codec._validator(kind)
    out = {"both": 0, "neither": 0, "only_fast": None, "only_jsonschema": None, "n_only_fast": 0,
           "n_only_jsonschema": 0}
    for i in range(n):
        obj = mutated(EXAMPLES[kind][i % len(EXAMPLES[kind])], rng)
        a, b = fast(obj), slow.is_valid(obj)
        if a and b:
            out["both"] += 1
        elif not a and not b:
            out["neither"] += 1
        else:
            key = "only_fast" if a else "only_jsonschema"
            out["n_" + key] += 1
            out[key] = out[key] or json.dumps(obj)[:400]
    return out


@pytest.fixture
def fast_path(monkeypatch):
    monkeypatch.delenv("SOCBOTS_VALIDATOR", raising=False)
    codec._fast_validator.cache_clear()
    yield
    codec._fast_validator.cache_clear()


def test_every_example_is_valid_to_both_validators(fast_path):
    assert set(EXAMPLES) == set(codec.kinds()), f"kinds without an example: {set(codec.kinds()) - set(EXAMPLES)}"
    for kind, examples in EXAMPLES.items():
        for ex in examples:
            assert codec._validator(kind).is_valid(ex), f"{kind}: the example is not valid to jsonschema"
            assert codec._fast_accepts(kind, ex), f"{kind}: the example is not valid to jsonschema-rs"


@pytest.mark.parametrize("kind", sorted(EXAMPLES))
def test_the_fast_validator_accepts_exactly_what_jsonschema_accepts(kind, request, fast_path):
    v = verdicts(kind, lambda obj: codec._fast_accepts(kind, obj), fuzz_examples(request.config, N))
    assert v["only_fast"] is None, f"{kind}: jsonschema-rs accepted what jsonschema refuses: {v['only_fast']}"
    assert v["only_jsonschema"] is None, f"{kind}: jsonschema-rs refused a valid payload: {v['only_jsonschema']}"
    assert v["both"] > 0 and v["neither"] > 0, f"{kind}: the mutations never reached both verdicts: {v}"


def test_the_comparison_finds_a_fast_validator_that_is_looser_than_the_schema():
    """The check above can fail: a fast validator built from the arena schema without its bounds and without
    additionalProperties accepts mutated payloads that jsonschema refuses, and the comparison names one."""
    def loosen(node):
        if isinstance(node, dict):
            return {k: loosen(v) for k, v in node.items()
                    if k not in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "additionalProperties")}
        if isinstance(node, list):
            return [loosen(v) for v in node]
        return node
    loose = jsonschema_rs.validator_for(loosen(codec.schema("arena_config")))
    v = verdicts("arena_config", loose.is_valid, 200)
    assert v["only_fast"] is not None and v["n_only_jsonschema"] == 0, v


def test_socbots_validator_jsonschema_switches_the_fast_path_off_and_decode_still_judges(monkeypatch):
    bundle = json.dumps(EXAMPLES["sensors"][0])
    bad = json.dumps({**EXAMPLES["sensors"][0], "ir": [0.1] * 7})
    codec._fast_validator.cache_clear()
    monkeypatch.setenv("SOCBOTS_VALIDATOR", "jsonschema")
    try:
        assert codec._fast_validator("sensors") is None, "SOCBOTS_VALIDATOR=jsonschema left the fast path on"
        assert codec.decode("sensors", bundle) == json.loads(bundle)
        with pytest.raises(codec.PayloadError, match="field 'ir'"):
            codec.decode("sensors", bad)
    finally:
        codec._fast_validator.cache_clear()
