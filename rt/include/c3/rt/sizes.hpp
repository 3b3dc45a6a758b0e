// RT-core sizes: the supervisor's geometry tables and the RT core's own tables.
//
// Units: counts unless the name says otherwise. RT safety: constants only; safe anywhere.
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/core/config.hpp"

namespace c3::rt {

// --- Safety geometry -----------------------------------------------------------------
inline constexpr std::size_t kCapsulesPerArm = 8;
inline constexpr std::size_t kMaxZonesPerArm = 8;  // forbidden joint-space polygons
inline constexpr std::size_t kMaxZoneVertices = 16;

// --- RT core (rt/) -------------------------------------------------------------------
inline constexpr std::size_t kCommandQueueCapacity = 32;      // control API -> RT task
inline constexpr std::size_t kStatusFaultsKept = 8;           // last faults in the status snapshot
inline constexpr std::size_t kLinkPointsPerArm = 8;           // FK points the capsules are built on
inline constexpr std::size_t kJitterHistogramBuckets = 1000;  // c3-jitter, 1 us buckets

static_assert(cfg::is_pow2(kCommandQueueCapacity));
}  // namespace c3::rt
