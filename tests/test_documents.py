"""Validation of the documents that cross boundaries."""

import json

import numpy as np
import pytest

from tooluse.core.documents import (
    Demonstrations,
    Pose,
    Skill,
    TaskConfig,
    export_schemas,
    load_document,
    loads_document,
)
from tooluse.core.errors import DocumentError
from tooluse.core.synthetic import make_demonstrations

POSE = {"position": [0.1, 0.2, 0.3], "quaternion": [0, 0, 0, 1]}


def demos_dict(**over):
    d = {
        "format": "tooluse.demonstrations/1",
        "task": "push",
        "tool": {"name": "stick"},
        "manipulandum": {"name": "block"},
        "demonstrations": [{"manipulandum_start": POSE, "manipulandum_goal": POSE, "tool_keyframes": [POSE, POSE]}],
    }
    d.update(over)
    return d


def test_nearly_unit_quaternion_is_normalised():
    p = Pose(position=[0, 0, 0], quaternion=[0, 0, 0, 1.0005])
    assert np.isclose(np.linalg.norm(p.quaternion), 1.0)


@pytest.mark.parametrize("q", [[0, 0, 0, 1.01], [0, 0, 0, 0], [1, 1, 0, 0]])
def test_quaternion_off_unit_rejected(q):
    with pytest.raises(ValueError, match="unit norm"):
        Pose(position=[0, 0, 0], quaternion=q)


@pytest.mark.parametrize("text", ['{"position": [NaN, 0, 0], "quaternion": [0,0,0,1]}',
                                  '{"position": [Infinity, 0, 0], "quaternion": [0,0,0,1]}'])
def test_nan_and_infinity_rejected(text):
    with pytest.raises(DocumentError, match="finite"):
        loads_document(text, Pose)


def test_one_keyframe_demonstration_rejected():
    d = demos_dict()
    d["demonstrations"][0]["tool_keyframes"] = [POSE]
    with pytest.raises(DocumentError, match="at least 2 tool keyframes"):
        loads_document(json.dumps(d), Demonstrations)


def test_empty_demonstrations_rejected():
    with pytest.raises(DocumentError, match="demonstrations"):
        loads_document(json.dumps(demos_dict(demonstrations=[])), Demonstrations)


def test_wrong_format_field():
    with pytest.raises(DocumentError, match="wrong format field"):
        loads_document(json.dumps(demos_dict(format="tooluse.demonstrations/2")), Demonstrations)


def test_oversized_document(tmp_path):
    f = tmp_path / "big.json"
    f.write_text(json.dumps(demos_dict()) + " " * 2000)
    with pytest.raises(DocumentError, match="too large"):
        load_document(f, Demonstrations, max_bytes=1000)


def test_truncated_file(tmp_path):
    f = tmp_path / "t.json"
    f.write_text(json.dumps(demos_dict())[:50])
    with pytest.raises(DocumentError, match="not valid JSON"):
        load_document(f, Demonstrations)


def test_unknown_fields_rejected():
    with pytest.raises(DocumentError, match="(?i)extra inputs"):
        loads_document(json.dumps({**demos_dict(), "surprise": 1}), Demonstrations)


def test_pose_matrix_round_trip():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    for _ in range(20):
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        T[:3, 3] = rng.normal(size=3)
        assert np.allclose(Pose.from_matrix(T).matrix(), T, atol=1e-12)


def test_task_config_defaults_and_params():
    c = TaskConfig.model_validate({"format": "tooluse.task-config/1", "manipulandum_start": POSE,
                                   "params": {"circles": 2, "scale": 1.5, "rotation_deg": 30}})
    assert c.params.circles == 2 and c.manipulandum_goal is None
    with pytest.raises(ValueError):
        TaskConfig.model_validate({"manipulandum_start": POSE, "params": {"scale": -1}})


def test_schemas_exported(tmp_path):
    paths = export_schemas(tmp_path)
    names = {p.name for p in paths}
    assert {"demonstrations-v1.schema.json", "skill-v1.schema.json", "trajectory-v1.schema.json",
            "task-config-v1.schema.json", "pose-v1.schema.json"} <= names
    for p in paths:
        assert json.loads(p.read_text())["type"] == "object"


def test_synthetic_demonstrations_validate_against_schema():
    doc = make_demonstrations("push", n=3)
    again = loads_document(doc.model_dump_json(), Demonstrations)
    for a, b in zip(again.demonstrations, doc.demonstrations):
        for ka, kb in zip(a.tool_keyframes, b.tool_keyframes):
            assert np.allclose(ka.matrix(), kb.matrix(), atol=1e-12)


def test_skill_hash_detects_change():
    from tooluse.core.tristar import learn_skill

    sk = learn_skill(make_demonstrations("push", n=8))
    assert sk.verify_hash()
    changed = sk.model_copy(update={"version": "9.9.9"})
    assert not changed.verify_hash()
    assert Skill.model_validate_json(sk.model_dump_json()).verify_hash()


def test_committed_schemas_are_current(tmp_path):
    """docs/schemas/ holds what the models export (run `tooluse schemas docs/schemas` after a change)."""
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs" / "schemas"
    for p in export_schemas(tmp_path):
        assert (docs / p.name).read_text() == p.read_text(), f"{p.name} is stale"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda q: sum(x * x for x in q) > 0.1))
def test_dumped_pose_parses_to_the_same_numbers(q):
    n = np.linalg.norm(q)
    p = Pose(position=[0.1, 0.2, 0.3], quaternion=[x / n for x in q])
    again = Pose.model_validate_json(p.model_dump_json())
    assert again.quaternion == p.quaternion
    assert Pose.model_validate_json(again.model_dump_json()).quaternion == p.quaternion


def test_skill_hash_survives_a_file_round_trip(tmp_path):
    from tooluse.core.documents import dump_document
    from tooluse.core.tristar import learn_skill

    for task in ("push", "screw", "stir", "write"):
        sk = learn_skill(make_demonstrations(task, n=6, seed=3))
        dump_document(sk, tmp_path / "s.json")
        back = load_document(tmp_path / "s.json", Skill)
        assert back.verify_hash(), task
        assert load_document(tmp_path / "s.json", Skill).compute_hash() == sk.content_hash


def test_canonical_json_of_a_dict_matches_the_model():
    from tooluse.core.documents import canonical_json
    from tooluse.core.tristar import learn_skill

    sk = learn_skill(make_demonstrations("screw", n=6, seed=1))
    raw = json.loads(sk.model_dump_json())  # includes None fields
    assert any(v is None for v in raw.values())
    assert canonical_json(raw, exclude={"content_hash"}) == canonical_json(sk, exclude={"content_hash"})


_COORD = st.floats(min_value=-2000.0, max_value=2000.0, allow_nan=False)
_QUAT = st.floats(min_value=-1.0005, max_value=1.0005, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(p=st.lists(_COORD, min_size=3, max_size=3), q=st.one_of(
    st.lists(_QUAT, min_size=4, max_size=4),
    st.lists(st.floats(min_value=-1.0, max_value=1.0, allow_nan=False), min_size=4, max_size=4).map(
        lambda v: [x / n for x in v] if (n := sum(x * x for x in v) ** 0.5) > 0 else v)))
def test_pose_validators_accept_refuse_and_normalise_as_the_plain_formulas(p, q):
    """The pose checks written out for speed give what ``max(|x|) > M`` and ``sqrt(sum(x * x))``
    gave: the same refusals and, to the bit, the same normalised quaternion."""
    import math

    from tooluse.core.documents import MAX_COORDINATE_M, QUATERNION_NORM_TOLERANCE

    n = math.sqrt(sum(x * x for x in q))
    ok = max(abs(x) for x in p) <= MAX_COORDINATE_M and abs(n - 1.0) <= QUATERNION_NORM_TOLERANCE
    try:
        pose = Pose(position=p, quaternion=q)
    except ValueError:
        assert not ok
        return
    assert ok
    assert pose.position == p
    assert pose.quaternion == (q if abs(n - 1.0) <= 1e-12 else [x / n for x in q])
