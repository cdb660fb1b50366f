// vdb_validate.hpp — a bounded structural check of an OpenVDB stream, run before OpenVDB
// reads it.
//
// OpenVDB 10 trusts every length and count in a file: a corrupted string length or node count
// makes it allocate gigabytes, and a lying compressed-block size makes it read past its
// buffers. validate_vdb_stream() walks the whole layout that openvdb::io::Stream reads, field
// by field, and checks each length against the bytes that remain before anything is sized by
// it. Light header: no OpenVDB include.
//
// Contract: validate_vdb_stream(BYTES, NAME) returns only if BYTES is one complete stream of
// file format 222-224 that io::Stream(in, /*delayLoad=*/false) can read in order without
// trusting a field the bytes do not back (the delayed path, which copies to a temporary file
// and seeks by stored offsets, is not covered: read_sdf_bytes does not use it):
//   header      magic, format version, hasGridOffsets flag (0/1), 36-character UUID;
//   metadata    file and grid MetaMaps: every name, type and value fits; names are unique;
//               the fixed-size types have their exact size (bool is 0 or 1);
//               "__delayedload" is parsed and its blosc arrays decoded; a type OpenVDB
//               registers but this check does not know is refused; a grid's
//               "is_saved_as_half_float" (which OpenVDB obeys) agrees with its type suffix;
//   grids       count bounded by the bytes left; each descriptor (name, type, instance
//               parent, offsets — checked against the layout when the file has offsets);
//               types Tree_float_5_4_3 and Tree_int32_5_4_3 only (optionally _HalfFloat);
//               unique names; instance parents that exist, are not instances, same type;
//               grid compression flags among zip, blosc and active-mask;
//   transform   linear maps only (Affine, Unitary, Scale, UniformScale, Translation,
//               ScaleTranslate, UniformScaleTranslate): finite, non-singular, and the
//               cached inverses consistent with the scale;
//   topology    one buffer; an int32 background other than -2^31; root tiles and children
//               at aligned, distinct origins within +-2^30; internal child and value masks
//               disjoint; every compressed value block (per-node flag 0-6, inactive values,
//               selection mask, then raw, zip or blosc data of exactly the size the node
//               needs); the 5-4-3 depth is fixed by the type, so no deeper tree can be read;
//   buffers     one value mask (equal to the topology's) and one value block per leaf, in
//               the order OpenVDB reads them; no bytes after the last grid.
// Anything else throws BadInputError with one line that names NAME, the grid, the field and
// its byte offset, and says what to do. A topology that implies more than 2^31 voxels (leaves
// count 512 each, active tiles their full volume) is refused too.
//
// Not checked: values themselves (NaN distances pass), and inside a tree's blosc block only
// the 16-byte header and block table (nbytes must equal the node's size, cbytes the block's):
// damaged compressed data there makes OpenVDB throw, which read_sdf_bytes reports. Zip blocks
// are inflated into a small scratch buffer to check their size. Time O(bytes); memory
// O(leaves + grids), never sized by a field; OpenVDB's own nodes may take up to ~35x the bytes
// (an empty internal node costs 1 KB on disk, 33 KB in memory).
#pragma once

#include <string>
#include <string_view>

namespace lm {

void validate_vdb_stream(std::string_view bytes, const std::string& display_name);

}  // namespace lm
