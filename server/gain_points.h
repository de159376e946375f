// The one copy of a table's grid point into its gain_points row.
// Thread-safe: pure function.
#ifndef GTGEN_SERVER_GAIN_POINTS_H_
#define GTGEN_SERVER_GAIN_POINTS_H_

#include "core/gain_table.h"
#include "storage/store.h"

namespace gtgen::server {

// The row of `point` (grid index point.index) of the table of heading
// `heading_index` (heading-to-go `heading_to_go_deg` [deg]); every other field
// is copied unchanged, in the same units.
storage::GainPointRecord ToGainPointRecord(const core::GridPoint& point, int heading_index,
                                           double heading_to_go_deg);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_GAIN_POINTS_H_
