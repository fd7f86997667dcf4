#pragma once
/// @file
/// The 3-D arable field in the field frame F (x along the rows, y across, z up, ground z = 0):
/// soybean rows of leaf clusters, weeds, edge trees or a fence, and procedural soil textures
/// (precomputed tiles with mip levels). Everything is generated from the scenario's seed.

#include <cstdint>
#include <vector>

#include "furrow/common/types.hpp"
#include "furrow/sim/scenario.hpp"

namespace furrow::sim {

/// A planar textured primitive: centre C, half-axes A and B (X = C + s·A + t·B, |s|,|t| ≤ 1).
struct Quad {
  Vec3<float> c, a, b;
  float albedo = 0.3f;
  std::uint8_t shape = 0;  ///< 0 leaf, 1 disc (foliage blob), 2 rectangle, 3 narrow leaf
};

/// A plant (or weed, or tree): its leaves and, for distant views, one foliage blob.
struct Plant {
  Vec3<float> centre;      ///< centre of the leaf cluster
  float radius = 0.2f;     ///< bounding radius
  float height = 0.4f;
  std::uint32_t first = 0, count = 0;  ///< leaves in Field::quads
  float blob_albedo = 0.3f;
  float blob_w = 0.2f, blob_h = 0.2f;  ///< half width and half height of the distant blob
  float half_len = 0.0f;               ///< groups: half length along the row (x)
};

/// A tiled texture with mip levels, float grey values, `size` × `size` texels at level 0.
struct MipTexture {
  int size = 0;
  float texel_m = 0.01f;
  std::vector<std::vector<float>> levels;
  std::vector<float> inv_texel;  ///< 1 / texel size of each level [1/m]
  int numLevels() const { return static_cast<int>(levels.size()); }
};

class Field {
 public:
  /// Builds the field covering furrows [furrow_min, furrow_max] of the scenario (plus margins).
  Field(const Scenario& sc, int furrow_min, int furrow_max);

  const Scenario& scenario() const { return sc_; }
  const std::vector<Quad>& quads() const { return quads_; }
  const std::vector<Plant>& plants() const { return plants_; }
  /// Plants of grid cell (i, j); cells are `cellSize()` metres square from (x0, y0).
  const std::vector<std::uint32_t>& cell(int i, int j) const { return cells_[j * nx_ + i]; }
  int cellsX() const { return nx_; }
  int cellsY() const { return ny_; }
  double cellSize() const { return cell_m_; }
  double x0() const { return gx0_; }
  double y0() const { return gy0_; }
  /// Distant level of detail: blobs standing for groups of consecutive plants of a row.
  const std::vector<Plant>& groups() const { return groups_; }
  const std::vector<std::uint32_t>& groupCell(int i, int j) const { return group_cells_[j * nx_ + i]; }
  /// Large objects always considered (trees, fence).
  const std::vector<std::uint32_t>& edgeObjects() const { return edge_; }

  /// Planted area: rows from index rowMin() to rowMax() at y = i · spacing, x in [0, L].
  int rowMin() const { return row_min_; }
  int rowMax() const { return row_max_; }
  double rowLength() const { return sc_.field.row_length_m; }
  /// Rectangle inside the edge (trees/fence): [xmin, xmax] × [ymin, ymax].
  double edgeXmin() const { return ex0_; }
  double edgeXmax() const { return ex1_; }
  double edgeYmin() const { return ey0_; }
  double edgeYmax() const { return ey1_; }
  double meanPlantHeight() const { return mean_h_; }

  const MipTexture& soilFine() const { return soil_fine_; }
  const MipTexture& soilCoarse() const { return soil_coarse_; }
  const MipTexture& cloudTexture() const { return clouds_; }
  /// Elevation of the distant tree line above the horizon [rad] at 1024 azimuth bins.
  const std::vector<float>& horizon() const { return horizon_; }

 private:
  void addPlant(double x, double y, double h, std::uint64_t key, bool weed);
  void addTree(double x, double y, std::uint64_t key);
  void addFencePost(double x, double y, double h);
  void addWire(double x0, double y0, double x1, double y1, double z);

  Scenario sc_;
  std::vector<Quad> quads_;
  std::vector<Plant> plants_;
  std::vector<std::vector<std::uint32_t>> cells_, group_cells_;
  std::vector<Plant> groups_;
  std::vector<std::uint32_t> edge_;
  int nx_ = 0, ny_ = 0;
  double cell_m_ = 2.0, gx0_ = 0, gy0_ = 0;
  int row_min_ = 0, row_max_ = 0;
  double ex0_ = 0, ex1_ = 0, ey0_ = 0, ey1_ = 0, mean_h_ = 0.4;
  MipTexture soil_fine_, soil_coarse_, clouds_;
  std::vector<float> horizon_;
};

}  // namespace furrow::sim
