//! uavcast-label (being written)
