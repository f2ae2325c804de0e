//! uavcast-vision (being written)
