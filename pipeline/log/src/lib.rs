//! uavcast-log (being written)
