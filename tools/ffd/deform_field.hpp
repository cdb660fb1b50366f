// deform_field.hpp — free-form deformation of a levelmesh distance field.
//
// HEAVY HEADER (OpenVDB): include only from library translation units.
//
// For every voxel y the deformed band can reach, the undeformed point x = X⁻¹(y) is
// found by Newton iterations (FfdLattice::inverse), φ is sampled there (trilinear)
// and so is the zone; the changed blocks are then re-distanced with sdfedit's engine,
// so |∇φ| = 1 again however the lattice stretched the field.
#pragma once

#include <cstdint>

#include "formats/vdb_file.hpp"
#include "tools/ffd/lattice.hpp"

namespace lm {

struct DeformFieldStats {
  std::uint64_t blocks_evaluated = 0;     // 8³ blocks sampled voxel by voxel
  std::uint64_t inverse_calls = 0;        // Newton inversions
  std::uint64_t inverse_failures = 0;     // of those, not converged (best estimate used)
  std::uint64_t voxels_redistanced = 0;   // band voxels after the deformation
  double seconds_inverse = 0;             // inverting the map and sampling
  double seconds_redistance = 0;          // restoring |∇φ| = 1
};

// Deforms FILE in place (nothing happens for an identity lattice). The caller has
// checked the lattice for folds. Throws BadInputError for a field whose transform
// is not a plain voxel scale.
DeformFieldStats deform_field(SdfFile& file, const FfdLattice& lattice);

}  // namespace lm
