"""The codec's two validators agree: the compiled jsonschema-rs validator, which accepts a payload on the fast
path, accepts nothing that jsonschema refuses.

Every payload kind starts from a real payload (a sensor bundle and a snapshot of the world, the arena config,
a learner's state, events, gripper commands); hypothesis then mutates it 1-3 times (a value replaced by any JSON
value, including integers beyond 64 bits, a key or an item removed, a key added) and both validators judge it.
"""
from __future__ import annotations

import copy
import json

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from msgs_json import codec
from tiers import fuzz_examples

pytest.importorskip("jsonschema_rs", reason="the fast path needs jsonschema-rs")
N = 400  # mutated payloads per kind (a quarter in the fast loop)

json_value = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6) | st.sampled_from(["open", "close", "up", "down", "puck", "A_dov", "mataric97_social"]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6)


def _examples() -> dict[str, list]:
    from learner_nodes.social import SocialLearner
    from msgs_json.arena import load_config
    from sim_bridge.world import World
    w = World(None, n_robots=2, seed=0)
    for _ in range(30):
        tick = w.step()
    bundle = dict(tick.sensors[1], deliveries={})
    learner = SocialLearner(1)
    return {"sensors": [bundle], "world_snapshot": [w.snapshot()], "arena_config": [load_config(None)],
            "learner_state": [learner.state_dict(0.0)],
            "gripper_command": [{"grip": "open"}, {"grip": "close", "lift": "up"}],
            "experiment_event": [{"stamp": 1.5, "robot": 1, "event": "rule_learned", "reinforcement": -5}]}


EXAMPLES = _examples()


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def _mutate(obj, data):
    paths = list(_paths(obj))
    path = data.draw(st.sampled_from(paths))
    op = data.draw(st.sampled_from(["replace", "nudge", "nudge", "remove", "add"]))
    if not path:
        return data.draw(json_value) if op == "replace" else obj
    parent = obj
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if op == "nudge":  # a value of the same kind, often at or past a bound: exercises minimum, maximum, enum, type
        v = parent[last]
        if isinstance(v, bool) or v is None:
            parent[last] = data.draw(st.sampled_from([True, False, None, 0, 1]))
        elif isinstance(v, (int, float)):
            span = 2.0 * abs(float(v)) + 1
            parent[last] = data.draw(st.sampled_from([0, -1, 1, 0.5, -1e-9, 1.0, 2.0, 255, 256, 2**31, 2**63, 2**64])
                                     | st.floats(-span, span) | st.just(float(v)) | st.just(-v))
        elif isinstance(v, str):
            parent[last] = data.draw(st.sampled_from(["", "open", "close", "up", "down", "puck", v + "x", v.upper()]))
        elif isinstance(v, list) and v:
            parent[last] = v[:-1] if data.draw(st.booleans()) else v + [copy.deepcopy(v[-1])]
        else:
            parent[last] = data.draw(json_value)
    elif op == "replace":
        parent[last] = data.draw(json_value)
    elif op == "remove":
        del parent[last]
    elif isinstance(parent, dict):
        parent[data.draw(st.text(max_size=8))] = data.draw(json_value)
    else:
        parent.append(data.draw(json_value))
    return obj


def test_every_example_is_valid_to_both_validators():
    for kind, examples in EXAMPLES.items():
        for ex in examples:
            assert codec._validator(kind).is_valid(ex), f"{kind}: the example is not valid to jsonschema"
            assert codec._fast_validator(kind).is_valid(ex), f"{kind}: the example is not valid to jsonschema-rs"
    assert set(EXAMPLES) == set(codec.kinds()), f"kinds without an example: {set(codec.kinds()) - set(EXAMPLES)}"


@pytest.mark.parametrize("kind", sorted(EXAMPLES))
def test_the_fast_validator_accepts_only_what_jsonschema_accepts(kind, request):
    seen = {"both": 0, "neither": 0, "only_jsonschema": 0}

    @given(st.data())
    @settings(max_examples=fuzz_examples(request.config, N), deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    def judge(data):
        obj = copy.deepcopy(data.draw(st.sampled_from(EXAMPLES[kind])))
        for _ in range(data.draw(st.integers(1, 3))):
            obj = _mutate(obj, data)
        obj = json.loads(json.dumps(obj))  # what a decode would see
        slow = codec._validator(kind).is_valid(obj)
        fast = codec._fast_accepts(kind, obj)
        assert slow or not fast, f"{kind}: jsonschema-rs accepted what jsonschema refuses: {json.dumps(obj)[:400]}"
        seen["both" if fast else "only_jsonschema" if slow else "neither"] += 1
    judge()
    # the mutations reach both sides of the schema, and the fast path takes (nearly) every valid payload
    assert seen["both"] > 0 and seen["neither"] > 0, f"{kind}: the mutations never reached both verdicts: {seen}"
    assert seen["only_jsonschema"] <= seen["both"] // 10, f"{kind}: the fast path misses valid payloads: {seen}"


def test_without_the_fast_validator_decode_refuses_and_accepts_the_same(monkeypatch):
    bundle = json.dumps(EXAMPLES["sensors"][0])
    bad = json.dumps({**EXAMPLES["sensors"][0], "ir": [0.1] * 7})
    with pytest.raises(codec.PayloadError) as fast_err:
        codec.decode("sensors", bad)
    codec._fast_validator.cache_clear()
    monkeypatch.setenv("SOCBOTS_VALIDATOR", "jsonschema")
    try:
        assert codec._fast_validator("sensors") is None
        assert codec.decode("sensors", bundle) == json.loads(bundle)
        with pytest.raises(codec.PayloadError) as slow_err:
            codec.decode("sensors", bad)
    finally:
        codec._fast_validator.cache_clear()
    assert str(fast_err.value) == str(slow_err.value), "the error message depends on the validator"
