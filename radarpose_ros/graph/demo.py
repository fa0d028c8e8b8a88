"""The demo graph, one process per node over DDS, with no radar attached.

A fake DCA1000 streams a simulated session (one person cycling through the
study's five poses in a furnished room, docs/simulator.md) as raw AWR1843 LVDS
frames over UDP on loopback -> dca1000_ingest (configures the fake card,
assembles frames by byte count) -> /radar/adc -> range_doppler (CFAR) ->
/radar/detections -> mvdr_pointcloud -> /radar/points -> pose_inference ->
/radar/skeleton. sim_ground_truth publishes the person's true skeleton for
every frame on /ground_truth/skeleton, and adc_monitor prints what it sees,
with the live MPJPE of the estimated skeletons against the truth.
"""
from __future__ import annotations

import socket
import sys
import time
from pathlib import Path

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.graph.launcher import Launcher, NodeFailure, NodeSpec, ProcessSpec
from radarpose_ros.paths import DEFAULT_RADAR_CFG, config_path
from radarpose_ros.topics import Topic

FAKE_DCA_IP = "127.0.0.2"
HOST_IP = "127.0.0.1"


DEMO_SCENE_SEED = 1
DEMO_SCENE_DURATION_S = 60.0


RECORDED_TOPICS = (Topic.POINTS, Topic.DETECTIONS, Topic.SKELETON, Topic.TRUTH,
                   Topic.DIAGNOSTICS)
PEOPLE_TOPICS = (Topic.SKELETONS, Topic.PEOPLE)  # recorded too with several people
MAX_DEMO_SUBJECTS = 3
# Several people move about where they stand (core.sim.procedural; a new person is only reported once it has
# moved: core.pose.tracking), followed by the model for people who move.
PEOPLE_MOTIONS = ("procedural:mixed", "procedural:turn")
PEOPLE_MODEL = "models/pose_motion.onnx"


def free_udp_port(ip: str) -> int:
    """A UDP port nobody holds on ``ip`` now (the kernel's choice), so that graphs run side by side."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((ip, 0))
        return probe.getsockname()[1]


def demo_specs(scene_seed: int = DEMO_SCENE_SEED, scene_duration_s: float = DEMO_SCENE_DURATION_S,
               bag: Path | None = None, snapshot: Path | None = None, record_raw: bool = False,
               monitor: bool = True, prerender: bool = False, subjects: int = 1) -> list:
    """The demo graph; ``monitor`` False leaves adc_monitor out, ``prerender`` makes the fake card simulate
    its whole (looping) session before it streams (the benchmarks use both: only the pipeline runs then).
    ``subjects`` people in the scene: with more than one, they move (PEOPLE_MOTIONS, PEOPLE_MODEL), and
    /radar/skeletons and /radar/people are recorded and scored by adc_monitor (the default region of interest,
    y +-2 m, holds people up to 1.05 m either side of boresight)."""
    if not 1 <= subjects <= MAX_DEMO_SUBJECTS:
        raise ValueError(f"the demo takes 1 to {MAX_DEMO_SUBJECTS} people, got {subjects}")
    several = subjects > 1
    motions = [a for m in PEOPLE_MOTIONS for a in ("--motion", m)] if several else []
    # Free ports, not the card's 4096 / 4098: demos (and the tests) run side by side on one machine.
    data_port, config_port = free_udp_port(HOST_IP), free_udp_port(FAKE_DCA_IP)
    specs = [
        ProcessSpec("fake_dca1000", [sys.executable, "-m", "radarpose_ros.cli", "fake-dca", "--host-ip", HOST_IP,
                                     "--bind-ip", FAKE_DCA_IP, "--source", "simulate", "--scene-seed",
                                     str(scene_seed), "--scene-duration", str(scene_duration_s),
                                     "--subjects", str(subjects), "--data-port", str(data_port),
                                     "--config-port", str(config_port)]
                    + motions + (["--prerender"] if prerender else [])),
        NodeSpec("dca1000_ingest", "radarpose_ros.nodes.dca1000_ingest",
                 {"host_ip": HOST_IP, "dca_ip": FAKE_DCA_IP, "configure_dca": True, "dca_timeout_s": 3.0, "dca_connect_wait_s": 30.0,
                  "data_port": data_port, "config_port": config_port},
                 # The card answers once it is up: after its simulation when it prerenders (~15 ms a frame a person).
                 delay_s=1.0 + (0.5 * scene_duration_s * subjects if prerender else 0.0)),
        NodeSpec("range_doppler", "radarpose_ros.nodes.range_doppler"),
        NodeSpec("mvdr_pointcloud", "radarpose_ros.nodes.mvdr_pointcloud"),
        NodeSpec("pose_inference", "radarpose_ros.nodes.pose_inference",
                 {"skeleton_from": "person", "model": str(config_path(PEOPLE_MODEL))} if several else {}),
        NodeSpec("sim_ground_truth", "radarpose_ros.nodes.sim_ground_truth",
                 {"scene_seed": scene_seed, "scene_duration_s": scene_duration_s, "subjects": subjects,
                  **({"motions": list(PEOPLE_MOTIONS)} if several else {})}),
    ]
    if monitor:
        specs.append(NodeSpec("adc_monitor", "radarpose_ros.nodes.adc_monitor",
                              {**({"snapshot_png": str(snapshot)} if snapshot is not None else {}),
                               **({"people": True} if several else {})}))
    if bag is not None:
        topics = RECORDED_TOPICS + (PEOPLE_TOPICS if several else ()) + ((Topic.ADC,) if record_raw else ())
        specs.append(ProcessSpec("recorder", [sys.executable, "-m", "radarpose_ros.cli", "record", *topics,
                                              "--out", str(bag)]))
    return specs


# The nodes a frame passes through on its way to a skeleton.
PIPELINE = ("dca1000_ingest", "range_doppler", "mvdr_pointcloud", "pose_inference")


def affinity_map(specs, pipeline_cpus: frozenset[int] | None, other_cpus: frozenset[int] | None) -> dict:
    """CPUs per process: the PIPELINE nodes on ``pipeline_cpus``, every other process on ``other_cpus``
    (None: wherever the kernel puts them). On the 2-core development machine it gave no consistent latency
    gain (docs/benchmarks.md); it is for machines with cores to spare."""
    out = {}
    for spec in specs:
        cpus = pipeline_cpus if spec.name in PIPELINE else other_cpus
        if cpus:
            out[spec.name] = cpus
    return out


def run_demo(duration_s: float = 10.0, out_dir: str | Path | None = "demo_output", record_raw: bool = False,
             pipeline_cpus: frozenset[int] | None = None, other_cpus: frozenset[int] | None = None,
             subjects: int = 1) -> int:
    """Run the demo graph of ``subjects`` people; with ``out_dir``, record an MCAP bag and a PNG snapshot there."""
    bag = snapshot = None
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        bag, snapshot = out_dir / f"demo_{stamp}", out_dir / f"demo_{stamp}.png"
    specs = demo_specs(bag=bag, snapshot=snapshot, record_raw=record_raw, subjects=subjects)
    launcher = Launcher(specs, affinity=affinity_map(specs, pipeline_cpus, other_cpus))
    people = "a simulated person" if subjects == 1 else f"{subjects} simulated people"
    print(f"radarpose demo: fake DCA1000 ({people}) --UDP--> dca1000_ingest --/radar/adc--> range_doppler "
          "--/radar/detections--> mvdr_pointcloud --/radar/points--> pose_inference --/radar/skeleton"
          f"{', /radar/skeletons' if subjects > 1 else ''}--> "
          "adc_monitor (+ sim_ground_truth --/ground_truth/skeleton--> adc_monitor), "
          f"{'until Ctrl-C' if not duration_s else f'for {duration_s:g} s'}", flush=True)
    if _run_graph(launcher, duration_s, "demo"):
        return 1
    if bag is not None:
        drawn = f"snapshot {snapshot}" if snapshot is not None and snapshot.exists() else \
            "no snapshot (no skeleton to draw yet)"
        print(f"radarpose demo: recorded {bag} (MCAP), {drawn}", flush=True)
    return 0


LIVE_NODES = (("dca1000_ingest", "radarpose_ros.nodes.dca1000_ingest"),
              ("range_doppler", "radarpose_ros.nodes.range_doppler"),
              ("mvdr_pointcloud", "radarpose_ros.nodes.mvdr_pointcloud"),
              ("pose_inference", "radarpose_ros.nodes.pose_inference"),
              ("adc_monitor", "radarpose_ros.nodes.adc_monitor"))


class RunError(RadarposeError, ValueError):
    """A live-graph parameter file that cannot be used; names the file and the cause."""


def live_specs(params_file: str | Path, uart_port: str | None = None, restart: bool = False) -> list:
    """The live graph (real AWR1843 + DCA1000): one NodeSpec per node, all reading one ROS parameter file."""
    import yaml

    path = Path(params_file)
    try:
        content = yaml.safe_load(path.read_text())
    except OSError as error:
        raise RunError(f"{path}: {error.strerror}") from None
    except yaml.YAMLError as error:
        raise RunError(f"{path}: not YAML ({error})") from None
    known = {name for name, _ in LIVE_NODES}
    if not isinstance(content, dict) or not content:
        raise RunError(f"{path}: expected one section per node ({', '.join(sorted(known))})")
    unknown = sorted(set(content) - known)
    if unknown:
        raise RunError(f"{path}: unknown node section(s) {unknown}; known: {sorted(known)}")
    for name, section in content.items():
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise RunError(f"{path}: section '{name}' has no ros__parameters mapping")
    on_failure = "restart" if restart else "stop"
    calibration = _cfg_calibration(content, path)
    specs = []
    for name, module in LIVE_NODES:
        overrides = {"uart_port": uart_port} if name == "dca1000_ingest" and uart_port is not None else {}
        if name == "range_doppler" and calibration:
            overrides = {"calibration": calibration}
        specs.append(NodeSpec(name, module, overrides, params_file=str(path.resolve()), on_failure=on_failure))
    return specs


def _cfg_calibration(content: dict, path: Path) -> str:
    """The radar .cfg's path when range_doppler has no ``calibration`` and the .cfg carries a
    compRangeBiasAndRxChanPhase that is not the identity (a board calibrated with TI's tools), else ''."""
    from radarpose_ros.core.dsp.calibration import CalibrationError, calibration_from_cfg_text

    section = (content.get("range_doppler") or {}).get("ros__parameters") or {}
    if section.get("calibration"):
        return ""
    ingest = (content.get("dca1000_ingest") or {}).get("ros__parameters") or {}
    cfg = Path(ingest.get("radar_cfg") or config_path(DEFAULT_RADAR_CFG))
    try:
        found = calibration_from_cfg_text(cfg.read_text(encoding="utf-8", errors="replace"), str(cfg))
    except OSError:
        return ""  # dca1000_ingest says what is wrong with the file
    except CalibrationError as error:
        raise RunError(f"{path}: radar_cfg {error}") from None
    if found is None or found.is_identity:
        return ""
    print(f"radarpose run: range_doppler applies the channel calibration of {cfg} (compRangeBiasAndRxChanPhase)",
          flush=True)
    return str(cfg.resolve())


def run_live(params_file: str | Path, uart_port: str | None = None, restart: bool = False,
             duration_s: float = 0.0, pipeline_cpus: frozenset[int] | None = None,
             other_cpus: frozenset[int] | None = None) -> int:
    specs = live_specs(params_file, uart_port, restart)
    launcher = Launcher(specs, affinity=affinity_map(specs, pipeline_cpus, other_cpus))
    print(f"radarpose run: {', '.join(name for name, _ in LIVE_NODES)} with {params_file}"
          f"{' (nodes restart when they fail)' if restart else ''}", flush=True)
    return _run_graph(launcher, duration_s, "run")


def _run_graph(launcher: Launcher, duration_s: float, command: str) -> int:
    """Run until ``duration_s`` (0 = Ctrl-C); 1 with one line when a node failed, else 0."""
    try:
        launcher.run(duration_s or None)
    except NodeFailure as failure:
        print(f"radarpose {command}: {failure}; the other nodes were stopped")
        return 1
    return 0
