"""`radarpose repair`: what a recording cut short (kill -9, a power cut, a full disk) still holds.

An MCAP file is written as a stream of records (schemas, channels, then chunks of messages) and closed
with a summary and an index; rosbag2 writes the bag's metadata.yaml at the end too. A recorder that
dies leaves the stream without them, and readers that start from the index refuse the file. This reads
the stream from the start, record by record (the ``mcap`` library's StreamReader, CRCs checked), keeps
every message up to the first damaged or missing record, and writes them into a new, complete bag with
the same topics and types. No ROS import.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from radarpose_ros.offline.bags import RELIABLE_QOS, RELIABLE_TYPES, SENSOR_QOS, BagError, BagWriter, message_class


@dataclasses.dataclass
class RepairReport:
    files: list[str] = dataclasses.field(default_factory=list)
    messages: dict[str, int] = dataclasses.field(default_factory=dict)  # per topic
    cut: list[str] = dataclasses.field(default_factory=list)  # where each damaged file stops, and why
    unknown_types: dict[str, str] = dataclasses.field(default_factory=dict)  # topic -> type not in our store

    @property
    def total(self) -> int:
        return sum(self.messages.values())


def _mcap_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if files:
            return files
        if list(path.glob("*.db3")):
            raise BagError(f"{path}: a sqlite3 bag; repair reads MCAP bags (sqlite3 keeps what it committed)")
    raise BagError(f"{path}: no .mcap file to repair")


def repair_bag(bag: str | Path, out: str | Path) -> RepairReport:
    """Every message readable from ``bag`` (a bag folder or one .mcap file) into the new bag ``out``."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    files = _mcap_files(Path(bag))
    report = RepairReport(files=[str(f) for f in files])
    with BagWriter(out, "mcap") as writer:
        added: set[str] = set()
        for path in files:
            schemas: dict[int, str] = {}
            channels: dict[int, tuple[str, str]] = {}
            try:
                with path.open("rb") as handle:
                    for record in StreamReader(handle, validate_crcs=True, record_size_limit=1 << 30).records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record.name
                        elif isinstance(record, Channel):
                            channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
                        elif isinstance(record, Message):
                            topic, type_name = channels.get(record.channel_id, ("", ""))
                            if not topic or topic in report.unknown_types:
                                continue
                            if topic not in added:
                                try:
                                    message_class(type_name)
                                except Exception:  # noqa: BLE001 (a type our store does not hold)
                                    report.unknown_types[topic] = type_name
                                    continue
                                writer.add_topic(topic, type_name,
                                                 RELIABLE_QOS if type_name in RELIABLE_TYPES else SENSOR_QOS)
                                added.add(topic)
                            writer.write(topic, record.log_time, bytes(record.data))
                            report.messages[topic] = report.messages.get(topic, 0) + 1
            except (McapError, EOFError, ValueError, OSError, KeyError, IndexError) as error:
                report.cut.append(f"{path.name}: {type(error).__name__}: {error}"
                                  if str(error) else f"{path.name}: {type(error).__name__}")
            except Exception as error:  # noqa: BLE001 (the library's own errors for a torn record vary)
                report.cut.append(f"{path.name}: {type(error).__name__}: {error}")
    return report
