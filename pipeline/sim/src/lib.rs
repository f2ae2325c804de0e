//! uavcast-sim (being written)
