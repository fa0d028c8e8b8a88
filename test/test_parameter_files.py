"""Every node's parameters are in its YAML file, and every YAML key is a declared parameter."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
NODE_FILES = {
    "adc_test_pattern": ("smoke.yaml", "adc_test_pattern.py"),
    "adc_monitor": ("smoke.yaml", "adc_monitor.py"),
    "dca1000_ingest": ("dca1000_ingest.yaml", "dca1000_ingest.py"),
    "range_doppler": ("range_doppler.yaml", "range_doppler.py"),
    "mvdr_pointcloud": ("mvdr_pointcloud.yaml", "mvdr_pointcloud.py"),
    "pose_inference": ("pose_inference.yaml", "pose_inference.py"),
    "sim_ground_truth": ("sim_ground_truth.yaml", "sim_ground_truth.py"),
    "gt_labeller": ("gt_labeller.yaml", "gt_labeller.py"),
}


def declared(module: str) -> set[str]:
    """The parameters a node module declares: by name, and every row of a pipeline stage it declares."""
    from radarpose_ros.core.dsp import pipeline

    source = (REPO / "radarpose_ros" / "nodes" / module).read_text()
    names = set(re.findall(r'\.declare\(\s*"(\w+)"', source))
    for table in re.findall(r'\.declare_stage\(\s*(\w+)\)', source):
        names |= {param.name for param in getattr(pipeline, table)}
    return names


@pytest.mark.parametrize("node", sorted(NODE_FILES))
def test_yaml_matches_declarations(node):
    yaml_name, module = NODE_FILES[node]
    params = yaml.safe_load((REPO / "config" / yaml_name).read_text())[node]["ros__parameters"]
    assert set(params) == declared(module)


@pytest.mark.parametrize("stage", ["range_doppler", "mvdr_pointcloud", "pose_inference"])
def test_pipeline_defaults_are_the_yaml_files_and_the_core_dataclasses(stage):
    """One source of defaults: core.dsp.pipeline's table reads the core dataclasses; the node's YAML says the same."""
    from radarpose_ros.core.dsp.pipeline import STAGE_PARAMETERS, PipelineParams

    yaml_name, _ = NODE_FILES[stage]
    params = yaml.safe_load((REPO / "config" / yaml_name).read_text())[stage]["ros__parameters"]
    for param in STAGE_PARAMETERS[stage]:
        assert params[param.name] == param.default, (stage, param.name)
        assert param.description
        if isinstance(param.default, (int, float)) and not isinstance(param.default, bool):
            assert param.range is not None, param.name
    assert PipelineParams.from_file(REPO / "config" / yaml_name) == PipelineParams()


def test_a_parameter_file_with_a_mistyped_or_bad_pipeline_parameter_is_one_error(tmp_path):
    from radarpose_ros.core.dsp.pipeline import PipelineParamError, PipelineParams

    bad = tmp_path / "bad.yaml"
    bad.write_text("range_doppler:\n  ros__parameters:\n    cfar_pfaa: 0.001\n")
    with pytest.raises(PipelineParamError, match="cfar_pfaa"):
        PipelineParams.from_file(bad)
    bad.write_text("mvdr_pointcloud:\n  ros__parameters:\n    window_frames: 0\n")
    with pytest.raises(PipelineParamError, match="window_frames.*range"):
        PipelineParams.from_file(bad)
    bad.write_text("pose_inference: [1, 2\n")
    with pytest.raises(PipelineParamError, match="not YAML"):
        PipelineParams.from_file(bad)
    bad.write_bytes(b"\xff\xfe\x00binary")  # a model or a bag given by mistake
    with pytest.raises(PipelineParamError, match="not a text file"):
        PipelineParams.from_file(bad)
    with pytest.raises(PipelineParamError, match="cannot read the parameter file"):
        PipelineParams.from_file(tmp_path)
    live = PipelineParams.from_file(REPO / "config" / "awr1843_live.yaml")
    assert live.range_doppler == PipelineParams().range_doppler


def test_every_node_module_is_covered():
    modules = {p.name for p in (REPO / "radarpose_ros" / "nodes").glob("*.py") if p.name != "__init__.py"}
    assert modules == {module for _, module in NODE_FILES.values()}


def _declarations():
    """(node module, parameter name, default AST node, keyword names) of every ParameterSet.declare call."""
    import ast

    for module in sorted({m for _, m in NODE_FILES.values()}):
        tree = ast.parse((REPO / "radarpose_ros" / "nodes" / module).read_text())
        for call in ast.walk(tree):
            if isinstance(call, ast.Call) and getattr(call.func, "attr", None) == "declare" and len(call.args) >= 3:
                yield module, ast.literal_eval(call.args[0]), call.args[1], {k.arg for k in call.keywords}


def test_every_numeric_parameter_has_a_range_and_every_one_a_description():
    import ast

    found = 0
    for module, name, default, keywords in _declarations():
        found += 1
        value = ast.literal_eval(default) if isinstance(default, (ast.Constant, ast.UnaryOp)) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            assert "range" in keywords, f"{module}: numeric parameter '{name}' has no range"
    from radarpose_ros.core.dsp.pipeline import STAGE_PARAMETERS

    assert found + sum(len(rows) for rows in STAGE_PARAMETERS.values()) >= 60  # the stages' rows: the test above


def test_nothing_unpickles_or_executes_data():
    """No pickle, no allow_pickle=True, no eval/exec of anything read from a file or a bag."""
    offenders = []
    for path in (REPO / "radarpose_ros").rglob("*.py"):
        text = path.read_text()
        for pattern in (r"\bimport pickle\b", r"allow_pickle\s*=\s*True", r"(?<![.\w])eval\(", r"(?<![.\w])exec\(",
                        r"torch\.load\(", r"\bimport (c)?pickle\b", r"yaml\.load\("):
            if re.search(pattern, text):
                offenders.append(f"{path.relative_to(REPO)}: {pattern}")
    assert not offenders, offenders


def test_the_live_parameter_file_has_only_declared_parameters():
    content = yaml.safe_load((REPO / "config" / "awr1843_live.yaml").read_text())
    for node, section in content.items():
        _, module = NODE_FILES[node]
        assert set(section["ros__parameters"]) <= declared(module), node
    assert set(content) == {"dca1000_ingest", "range_doppler", "mvdr_pointcloud", "pose_inference", "adc_monitor"}


def test_launch_files_compile_and_name_real_executables():
    """launch/*.launch.py run only on real ROS installs (no `launch` on PyPI): check what can be checked here."""
    import ast

    setup = (REPO / "setup.py").read_text()
    executables = set(re.findall(r'"(\w+)": "radarpose_ros\.nodes\.', setup))
    files = sorted((REPO / "launch").glob("*.launch.py"))
    assert len(files) >= 5
    for path in files:
        tree = ast.parse(path.read_text())
        compile(tree, str(path), "exec")
        named = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                 for kw in node.keywords if kw.arg == "executable" and isinstance(kw.value, ast.Constant)}
        assert named <= executables, f"{path.name}: {sorted(named - executables)}"
        for config in re.findall(r'"(\w+\.yaml)"', path.read_text()):
            assert (REPO / "config" / config).is_file(), f"{path.name}: config/{config}"

