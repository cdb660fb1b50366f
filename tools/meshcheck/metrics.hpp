// metrics.hpp — mesh-quality metrics of a face-based mesh: OpenFOAM v1912
// checkMesh's (geometry, non-orthogonality, skewness, aspect ratio, openness,
// face pyramids, face flatness, volume ratio) and ANSYS FLUENT's (orthogonal
// quality, equiangle and equivolume skewness, aspect ratio).
//
// Every formula is the one in ../shared/docs/METRICS.md; each item below names
// its section. The OpenFOAM ones follow v1912 operation by operation, in its
// summation order, so that on a mesh with the same node, face and cell order as
// an OpenFOAM polyMesh the values are those checkMesh computes (and their
// statistics agree with its printed 12 digits). That holds as long as the
// compiler does not fuse multiply-adds: the project builds with -std=c++17 and
// no -march, which keeps floating-point contraction off on x86-64.
//
// Orientation: the right-hand normal of a face's node list points from owner
// to neighbour, out of the domain on boundary faces (lm::Mesh's convention and
// OpenFOAM's). Meshes are taken as 3-D (all three directions geometric), which
// is what checkMesh reports for every lm::Mesh ("Mesh has 3 solution
// directions"); OpenFOAM's 2-D variants are not implemented.
//
// Light header: standard headers, formats/lmsh.hpp and libcommon/memory.hpp only (no TBB).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "formats/lmsh.hpp"
#include "libcommon/memory.hpp"

namespace lm {

// OpenFOAM's double-precision constants (METRICS.md §0) and checkMesh's fixed
// thresholds, which the callers' gates and reports refer to.
constexpr double kFoamSmall = 1e-15;
constexpr double kFoamVSmall = 1e-300;
constexpr double kFoamRootVSmall = 1e-150;
constexpr double kFoamGreat = 1e15;
constexpr double kClosedThreshold = 1e-6;      // cell and boundary openness
constexpr double kAspectThreshold = 1000;      // checkMesh aspect ratio
constexpr double kNonOrthThresholdDeg = 70;    // "severely non-orthogonal", reported only
constexpr double kSkewThreshold = 4;           // checkMesh skewness, boundary faces too

// Face centres and area vectors (METRICS.md §1.1; v1912
// primitiveMeshFaceCentresAndAreas.C): triangles directly, other faces as a
// fan of triangles about the vertex average, the centre weighted by triangle
// area magnitudes (v1912, not the Foundation's projected areas). A face whose
// triangles' areas sum below ROOTVSMALL gets the vertex average and a zero
// area vector. area[f] is |A_f| times the unit normal, owner to neighbour.
struct FaceGeometry {
  FillLaterVector<std::array<double, 3>> centre, area;  // one per face
};
FaceGeometry face_geometry(const Mesh& mesh);

// Cell centres and signed volumes (METRICS.md §1.2; v1912
// primitiveMeshCellCentresAndVols.C) from face-pyramids about the mean of the
// cell's face centres. Each cell sums its owned faces in face order, then the
// faces it neighbours in face order: OpenFOAM's order. An inverted cell gets a
// negative volume; a cell with |3V| <= VSMALL gets the face-centre mean as its
// centre; a cell with no faces gets centre NaN and volume 0 (OpenFOAM's 0/0).
// FACES must be face_geometry(MESH).
struct CellGeometry {
  FillLaterVector<std::array<double, 3>> centre;  // one per cell
  FillLaterVector<double> volume;                 // signed, one per cell
};
CellGeometry cell_geometry(const Mesh& mesh, const FaceGeometry& faces);

// A cell's faces in OpenFOAM's accumulation order: those it owns in face
// order, then those it neighbours in face order (the two global loops of
// primitiveMeshCellCentresAndVols.C and cellClosedness, seen from one cell).
// CSR: cell c's faces are faces[offsets[c] .. offsets[c + 1]).
// A list of faces of one cell (a view into a CellFaces, or any list a caller
// holds, such as the faces of two cells about to be merged).
// Face numbers are 32-bit (cell_faces() refuses a mesh of 2^32 faces or
// more): half the memory of the lists, which take two entries per face.
struct FaceList {
  const std::uint32_t* first = nullptr;
  std::size_t count = 0;
  const std::uint32_t* begin() const { return first; }
  const std::uint32_t* end() const { return first + count; }
};
struct CellFaces {
  std::vector<std::size_t> offsets;
  FillLaterVector<std::uint32_t> faces;
  FaceList of(std::size_t c) const { return {faces.data() + offsets[c], offsets[c + 1] - offsets[c]}; }
};
CellFaces cell_faces(const Mesh& mesh);
// cell_geometry() with the cells' faces CF = cell_faces(MESH) already at hand.
CellGeometry cell_geometry(const Mesh& mesh, const FaceGeometry& faces, const CellFaces& cf);
// The cell on the other side of internal face F from its cell C.
inline std::size_t across(const Mesh& mesh, std::size_t f, std::size_t c) {
  return std::size_t(std::size_t(mesh.face_owner[f]) == c ? mesh.face_neighbour[f] : mesh.face_owner[f]);
}

// One entity at a time, for callers that move a few nodes and re-measure only
// what they touch (node optimisation). Each is the very code the whole-mesh
// functions run, so a value agrees with compute_quality()'s to the last bit
// once every face and cell it depends on is up to date.
// FG.centre[F] and FG.area[F] from MESH's nodes (face_geometry(), one face).
void update_face_geometry(const Mesh& mesh, std::size_t f, FaceGeometry& fg);
// CG.centre[C] and CG.volume[C] from FG's values of C's faces FACES, in
// OpenFOAM's order (cell_geometry(), one cell). A face counts as C's own when
// MESH.face_owner is C, else as neighboured.
void update_cell_geometry(const Mesh& mesh, const FaceGeometry& fg, std::size_t c, FaceList faces,
                          CellGeometry& cg);
// QualityMetrics::face_orthogonality[F] (1 on a boundary face).
double face_orthogonality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f);
// The angle of a face orthogonality, degrees (QualityMetrics::non_orthogonality_deg on internal faces).
double non_orthogonality_deg(double cosine);
// QualityMetrics::skewness[F]: internal or boundary by F's neighbour.
double face_skewness(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f);
// face_skewness() of F in two steps, its start (the skew vector and the
// floor of its denominator) found once: at_most() without F's nodes, which
// can only raise the denominator, so at least exact() (NaN where that is),
// for gates that need only know the skewness is well inside; then exact(),
// face_skewness() itself, where that is not enough. MESH and FG must outlive
// it (it keeps F's centre by reference; CG is read only here).
class FaceSkewness {
 public:
  FaceSkewness(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f);
  double at_most() const { return sv_length_ / fd_floor_; }
  double exact() const;

 private:
  const Mesh& mesh_;
  std::size_t f_;
  const std::array<double, 3>& fc_;
  std::array<double, 3> sv_;
  double sv_length_, fd_floor_;
};
// QualityMetrics::fluent_orthogonal_quality[C] from its faces FACES (at least one).
// FACE_COSINE, when given, holds face_orthogonality() of every face, computed
// once for the two cells of a face (the same number).
double orthogonal_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                          FaceList faces, const double* face_cosine = nullptr);
// The same with COSINES[i] = face_orthogonality() of FACES' i-th face (any
// value where that face is a boundary face), for a caller that needs the
// cosines itself.
double orthogonal_quality_from_cosines(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                                       FaceList faces, const double* cosines);

// checkMesh's non-orthogonality statistics (METRICS.md §2.1), over internal
// faces only (a single-process lm::Mesh has no coupled faces).
struct NonOrthogonalityStats {
  std::size_t faces = 0;       // internal faces summed; 0: checkMesh prints no Max/average line
  double max_deg = 0;          // acos(min cos), degrees; NaN when faces == 0
  double average_deg = 0;      // acos(mean cos) — not the mean angle; NaN when faces == 0
  std::size_t severe = 0;      // cos < cos(70°) and cos > SMALL: reported, not a failure
  std::size_t errors = 0;      // cos < cos(70°) and cos <= SMALL (>= 90°): checkMesh fails
};
// The statistics from every face's orthogonality (QualityMetrics::face_orthogonality),
// summed serially in face order as checkMesh sums them.
// FACE_ORTHOGONALITY has one entry per face of MESH.
NonOrthogonalityStats non_orthogonality_stats(const Mesh& mesh, const double* face_orthogonality);
// §2.3's Σ A_f / (Σ |A_f| + VSMALL) over the boundary faces, serially in face order.
std::array<double, 3> boundary_openness(const Mesh& mesh, const FaceGeometry& fg);

// One face's entries of the per-face vectors of QualityMetrics below (the
// same names, the same definitions), for callers that reduce them as they go
// instead of keeping them all.
struct FaceQuality {
  double area = 0, orthogonality = 1, non_orthogonality_deg = 0, skewness = 0, flatness = 1;
  double owner_pyramid_volume = 0, neighbour_pyramid_volume = 0, volume_ratio = 1;
  std::uint8_t pyramid_errors = 0;
};
// With PYRAMID_VOLUMES false the two pyramid volumes are left NaN and only
// pyramid_errors is computed: the same verdict, without OpenFOAM's second
// face centre wherever the volume is clear of the threshold by more than the
// two centres' round-off can move it.
FaceQuality face_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t f,
                         bool pyramid_volumes = true);

// One cell's entries of the per-cell vectors of QualityMetrics that do not
// take the maximum of a face metric (openness, aspect_ratio and the four
// FLUENT ones), from its faces FACES in OpenFOAM's order (CellFaces::of).
// SCRATCH is reused from cell to cell, so that a loop allocates once.
struct CellQuality {
  double openness = 0, aspect_ratio = 0;
  double orthogonal_quality = 0, equiangle_skewness = 0, equivolume_skewness = 0, fluent_aspect_ratio = 0;
};
struct CellQualityScratch {
  std::vector<std::uint32_t> nodes;
  std::vector<double> area_magnitude;
};
// FACE_COSINE as for orthogonal_quality().
CellQuality cell_quality(const Mesh& mesh, const FaceGeometry& fg, const CellGeometry& cg, std::size_t c,
                         FaceList faces, CellQualityScratch& scratch, const double* face_cosine = nullptr);

// Every metric of one mesh. Per-face vectors have face_count() entries,
// per-cell vectors cell_count(). Boundary faces are those with neighbour -1.
struct QualityMetrics {
  // ---- Geometry (§1) --------------------------------------------------------
  FillLaterVector<std::array<double, 3>> face_centre;   // x_f (§1.1)
  FillLaterVector<std::array<double, 3>> face_area_vector;  // A_f (§1.1)
  std::vector<double> face_area;                        // |A_f|; checkMesh fails if min < VSMALL (§2.3)
  FillLaterVector<std::array<double, 3>> cell_centre;   // C (§1.2)
  FillLaterVector<double> volume;                       // signed V (§1.2); checkMesh fails if any < VSMALL

  // ---- checkMesh, per face ------------------------------------------------
  // cos θ_f = (d·A_f)/(|d||A_f| + ROOTVSMALL), d = C_N - C_P (§2.1); 1 on
  // boundary faces, which checkMesh does not check.
  std::vector<double> face_orthogonality;
  // θ_f = acos(clamp(cos θ_f, -1, 1)) in degrees (§2.1); 0 on boundary faces.
  std::vector<double> non_orthogonality_deg;
  // §2.2: faceSkewness on internal faces, boundaryFaceSkewness (the cell
  // mirrored across the face, fd from 0.4|d|) on boundary faces. checkMesh
  // fails on any face > 4; snappy's limits are 4 internal, 20 boundary.
  std::vector<double> skewness;
  // §2.8: |A_f| / (Σ|½ (p_{i+1}-p_i)×(x_f-p_i)| + ROOTVSMALL), in (0, 1];
  // 1 for triangles and for faces with |A_f| <= ROOTVSMALL, which checkMesh
  // leaves out of its min/average. Reported only (checkMesh counts < 0.8).
  std::vector<double> flatness;
  // §2.5: face-pyramid volumes (1/3) A·(x - C) with A and x recomputed as
  // v1912's face::areaNormal/face::centre do (they differ from §1.1 in the
  // last bits). owner_pyramid_volume = (1/3) A·(x_f - C_P), must be > -SMALL;
  // neighbour_pyramid_volume = (1/3) A·(C_N - x_f), NaN on boundary faces.
  std::vector<double> owner_pyramid_volume, neighbour_pyramid_volume;
  // Per face, how many of its pyramids are below -SMALL (0, 1 or 2).
  std::vector<std::uint8_t> pyramid_errors;
  // §2.11: min(V_P, V_N)/(max(V_P, V_N) + VSMALL) with signed volumes, in
  // (0, 1] for valid cells (larger/smaller volume is its reciprocal); 1 on
  // boundary faces, which checkMesh excludes. checkMesh fails below 0.01.
  std::vector<double> volume_ratio;

  // ---- checkMesh, per cell ------------------------------------------------
  // §2.3: max_k |Σ s_f A_f,k| / (Σ |A_f,k| + ROOTVSMALL), s = +1 owner, -1
  // neighbour. The cell is open (checkMesh fails) when it is > 1e-6.
  std::vector<double> openness;
  // §2.4: max(max_k M_k/(min_k M_k + ROOTVSMALL), (M_x+M_y+M_z)/6 / max(ROOTVSMALL, V)^(2/3)),
  // M = Σ |A_f| component-wise; checkMesh fails above 1000 (and reports no
  // aspect ratio when any cell is open).
  std::vector<double> aspect_ratio;
  // §2.13 (checkMesh -writeFields): max of non_orthogonality_deg over the
  // cell's faces (boundary faces count 0), max of skewness over its faces.
  std::vector<double> cell_non_orthogonality_deg, cell_skewness;
  // min of volume_ratio over the cell's faces (1 without internal faces).
  std::vector<double> cell_volume_ratio;

  // ---- FLUENT, per cell (§4) --------------------------------------------------
  // §4.1: min over faces of min(A·f/(|A||f|), A·c/(|A||c|)), A out of the
  // cell, f = x_f - C, c = C_nb - C; the c term is face_orthogonality (the
  // same number, §4.1 "Relation to OpenFOAM") and is left out on boundary
  // faces. Denominators get + ROOTVSMALL; the result is at most 1. This is the
  // Fluent-solver definition for every cell type: the Ansys Meshing variant
  // min(orthogonality, 1 - skewness) for tets, prisms and pyramids is not
  // applied (METRICS.md leaves it open, and §5.2's reference values exclude it).
  std::vector<double> fluent_orthogonal_quality;
  // §4.2: max over the corners of the cell's faces of
  // max((θmax-θe)/(180-θe), (θe-θmin)/θe), θ the corner angle between the
  // two edges at a face vertex, θe = 60 on triangles and 90 on quadrilaterals
  // (so prisms and pyramids take the worse of both). NaN for Polyhedron cells
  // and for any cell with a face of more than 4 nodes: no source defines θe
  // for them (§4.2, §7).
  std::vector<double> fluent_equiangle_skewness;
  // §4.3: (V_opt - V)/V_opt, V_opt = (8√3/27) R³ for the circumradius R of the
  // tet's four nodes and V its signed volume (§1.2), so an inverted tet gives
  // > 1 and a degenerate one (no finite circumsphere) 1. Equals 1 - OpenFOAM's
  // tet quality. NaN for every cell that is not a Tet, and for a Tet cell
  // whose faces do not use exactly four nodes.
  std::vector<double> fluent_equivolume_skewness;
  // §4.4: max(D)/min(D), D the distances |n̂_f·(x_f - C)| to every face and
  // |x_v - C| to every node of the cell (a cube is √3, not 1); +inf when the
  // smallest is 0.
  std::vector<double> fluent_aspect_ratio;

  // ---- Whole-mesh statistics, as checkMesh sums them ----------------------
  // §2.3: Σ A_f / (Σ |A_f| + VSMALL) over all boundary faces in face order;
  // checkMesh fails when a component's magnitude is > 1e-6.
  std::array<double, 3> boundary_openness{0, 0, 0};
  NonOrthogonalityStats non_orthogonality;
  // §2.5: checkMesh's "N faces are incorrectly oriented", which counts
  // pyramids (a face can add 2), and the number of distinct faces.
  std::size_t pyramid_error_count = 0, pyramid_error_faces = 0;
};

// All metrics of MESH, which must satisfy mesh_problem() (node ids, owners and
// neighbours in range; not checked here). Runs on TBB's threads in fixed
// blocks; every value is computed by one thread alone and every sum runs
// serially in face order, so results are bit-identical for any thread count.
QualityMetrics compute_quality(const Mesh& mesh);

}  // namespace lm
