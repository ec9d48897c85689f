"""Writing bags: a new bag, its topics, checkpoints that survive a crash (fsync)."""

from __future__ import annotations

import os
from pathlib import Path

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

from .topics import TYPESTORE, BagError, bag_name, qos_profile


def open_writer(path: Path, storage: str = "mcap", compress: bool = False) -> Writer:
    """A new bag at ``path`` (which must not exist)."""
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f"storage must be mcap or sqlite3, got {storage!r}")
    w = Writer(path, version=9, storage_plugin=plugin)
    if compress and plugin == StoragePlugin.MCAP:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    if plugin == StoragePlugin.SQLITE3:
        # Uncommitted pages stay in memory: the file only changes at a commit
        # (a checkpoint), so a crash between commits leaves it consistent.
        w.storage.conn.execute("PRAGMA cache_spill=OFF")
    return w


def add_topic(writer: Writer, topic: str, msgtype: str, depth: int = 1000):
    return writer.add_connection(
        bag_name(topic), msgtype, typestore=TYPESTORE, offered_qos_profiles=[qos_profile(depth)]
    )


def checkpoint(writer: Writer) -> bool:
    """Make what was written so far survive a crash (SIGKILL, power loss).

    mcap storage: close the pending chunk (or, before the first message, put
    the schema and channel records into the data section), flush and fsync the
    file: a file cut after this point keeps every message written so far as
    complete chunks. sqlite3 storage: commit the open transaction. Both then
    write metadata.yaml for the messages so far (atomically, by rename, then
    fsync), so that the directory is a bag from the first checkpoint on.
    Returns False for a storage it does not know (nothing done).
    """
    from io import BytesIO

    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

    storage = writer.storage
    if isinstance(storage, Sqlite3Writer):
        storage.conn.commit()
        ident = "sqlite3"
    elif isinstance(storage, McapWriter):
        if storage.chunk.msgs:
            storage.close_chunk()
        elif storage.chunk.bio.tell():
            # schemas and channels only: as plain records, not as an empty chunk
            storage.bio.write(storage.chunk.bio.getbuffer())
            storage.chunk.bio = BytesIO()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())
        ident = "mcap"
    else:
        return False
    _write_metadata(writer, ident, storage.path.name)
    return True


def _write_metadata(writer: Writer, ident: str, filename: str) -> None:
    from io import StringIO

    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.rosbag2.metadata import dump_qos_v9
    from ruamel.yaml import YAML

    count = sum(writer.counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    info = {
        "version": writer.version,
        "storage_identifier": ident,
        "relative_file_paths": [filename],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": c.topic,
                    "type": c.msgtype,
                    "serialization_format": c.ext.serialization_format,
                    "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                    "type_description_hash": c.digest,
                },
                "message_count": writer.counts[c.id],
            }
            for c in writer.connections
            if isinstance(c.ext, ConnectionExtRosbag2)
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [
            {
                "path": filename,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": None,
        "ros_distro": "rosbags",
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, text)
    tmp = writer.metapath.with_suffix(".yaml.tmp")
    with open(tmp, "w", encoding="utf8") as f:
        f.write(text.getvalue())
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(writer.metapath)
    _fsync(writer.metapath.parent)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    """fsync a bag directory's files and the directory (after a close: power-loss safe)."""
    for p in [*Path(path).iterdir(), Path(path)]:
        _fsync(p)
