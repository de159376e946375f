// The one copy of a table's grid points into their gain_points rows.
// Thread-safe: pure functions.
#ifndef GTGEN_SERVER_GAIN_POINTS_H_
#define GTGEN_SERVER_GAIN_POINTS_H_

#include <vector>

#include "core/gain_lattice.h"
#include "core/gain_table.h"
#include "storage/store.h"

namespace gtgen::server {

// The row of `point` (grid index point.index) of the table of heading
// `heading_index` (heading-to-go `heading_to_go_deg` [deg]); every other field
// is copied unchanged, in the same units. No lattice fields.
storage::GainPointRecord ToGainPointRecord(const core::GridPoint& point, int heading_index,
                                           double heading_to_go_deg);

// The lattice fields of `point` as its `gains` entry has them
// (core::LatticePointToJson): the stored lift functions and the derived C_L
// and mu gains (core::ToPolar); NaN digits stay NaN (NULL: not applicable).
storage::LatticeGainFields ToLatticeGainFields(const core::LatticePoint& point);

// Every row of `table`, as its `gains` entries: a symmetric table's grid
// points; a 3-D table's lattice points in the lattice's order, each with its
// lattice fields, those of heading 0 with the symmetric table's fields as they
// are (the table's ToJson does the same), the others with their C_L and C_L
// gains (core::SymmetricView).
std::vector<storage::GainPointRecord> GainPointRecords(const core::GainTable& table);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_GAIN_POINTS_H_
