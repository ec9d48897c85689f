"""rosbag2 bags through the ``rosbags`` library: the suite's topics, reading and writing.

Bags are rosbag2 directories (metadata.yaml + .mcap or .db3) with the message
definitions and type hashes of ROS 2 Jazzy, so ``ros2 bag info/play`` read them.

One concept a module, each importing only those before it (no circle):
:mod:`.topics` (names, types, QoS, header stamps), :mod:`.writer` (new bags,
checkpoints), :mod:`.cdr` (numpy decoding of serialized messages),
:mod:`.pairing` (exact-stamp pairing), :mod:`.recovery` (unfinalised, cut or
damaged storage files), :mod:`.reader` (open, stream, read). The names below
are what users and the nodes import from ``sensorless_speed_ros.bag``.
"""

from __future__ import annotations

from . import cdr, pairing, reader, recovery, topics, writer  # noqa: F401
from .cdr import (  # noqa: F401
    _U32,
    _deserialize_lenient,
    _fill_columns,
    _first_names,
    _header_stamps,
    _joint_index,
    _joint_layout,
    _rows_of,
    batch_rows,
    truth_arrays,
    vector_rows,
)
from .pairing import (  # noqa: F401
    WindowPairer,
    _occurrence,
    pair_in_order,
)
from .reader import (  # noqa: F401
    CHUNK_BYTES,
    CHUNK_MESSAGES,
    BagSamples,
    BagSource,
    IndexBroken,
    SampleStream,
    _collect,
    _declared_messages,
    _match_topic,
    _one_line,
    _progress,
    _recovered,
    open_bag,
    read_samples,
    stream_samples,
)
from .topics import (  # noqa: F401
    _HEADER,
    ROLES,
    SUITE_TOPICS,
    TYPESTORE,
    BagError,
    bag_name,
    header_stamp_ns,
    qos_profile,
)
from .writer import (  # noqa: F401
    _fsync,
    _write_metadata,
    add_topic,
    checkpoint,
    fsync_dir,
    open_writer,
)
