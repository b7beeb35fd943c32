"""rosbag2 bags (MCAP storage) without ROS: write, read, decode to columns, repair.

Writing (the recorder node uses this; messages are the CDR bytes as received)::

    from ifoadrc_core.bags import BagWriter
    with BagWriter("run1", compression="zstd") as bag:
        cid = bag.add_topic("/plant/state", "sensor_msgs/msg/JointState")
        bag.write(cid, log_time_ns, cdr_bytes)

Reading (typed columns for scoring, decoded with numpy a chunk at a time)::

    from ifoadrc_core.bags import open_bag
    with open_bag("run1") as bag:
        bag.require(["/plant/state"])
        state = bag.series("/plant/state")          # TopicSeries
        t_ns, speed = state.stamp_ns(), state.named("velocity", "rotor")
        params = read_parameter_log(bag)            # snapshot + changes

A bag cut short by SIGKILL: ``open_bag(path, tolerant=True)`` reads every complete chunk;
``repair_bag(path)`` (``ifoadrc bag repair BAG``) rebuilds the file for every other reader.
Every failure is a :class:`BagError` with a one-line message naming the file.

:func:`observer_replay` runs a core ESO (``ifoadrc_core.observers``) over a bag's recorded
measurement and command. Needs mcap, rosbags, zstandard and lz4 (not ROS).
"""
from ._errors import BagError
from ._metadata import (
    METADATA_FILE, METADATA_VERSION, ROOT_KEY, QosProfile, build_metadata, read_metadata, validate_metadata)
from ._msgdefs import MessageDefinition, message_definition, share_dirs
from ._observer import ObserverTrace, SignalRef, observer_replay, pair_samples, read_signal
from ._params import (
    EVENTS_TOPIC, SNAPSHOT_TOPIC, ParameterChange, ParameterLog, encode_parameter_event,
    read_parameter_log)
from ._reader import Bag, RawMessage, TopicInfo, TopicSeries, open_bag
from ._repair import RepairReport, repair_bag
from ._writer import RECORDING_METADATA, BagWriter

__all__ = [
    "Bag", "BagError", "BagWriter", "EVENTS_TOPIC", "METADATA_FILE", "METADATA_VERSION",
    "MessageDefinition", "ObserverTrace", "ParameterChange", "ParameterLog", "QosProfile", "RECORDING_METADATA",
    "ROOT_KEY", "RawMessage", "RepairReport", "SNAPSHOT_TOPIC", "SignalRef", "TopicInfo", "TopicSeries",
    "build_metadata", "encode_parameter_event", "message_definition", "observer_replay",
    "open_bag", "pair_samples", "read_metadata", "read_parameter_log", "read_signal",
    "repair_bag", "share_dirs", "validate_metadata",
]
