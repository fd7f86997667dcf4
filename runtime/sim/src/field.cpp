#include "furrow/sim/field.hpp"

#include <algorithm>
#include <cmath>

#include "furrow/sim/random.hpp"

namespace furrow::sim {

namespace {

float hashUnit(std::uint64_t a, std::uint64_t b) {
  return static_cast<float>(Rng::hash(a, b) >> 40) * (1.0f / 16777216.0f);
}

// Tileable value noise: lattice of `cells` per tile, smooth (quintic) interpolation; u, v in
// [0, 1) tile units.
float valueNoise(float u, float v, int cells, std::uint64_t key) {
  const float x = u * cells, y = v * cells;
  const int xi = static_cast<int>(std::floor(x)), yi = static_cast<int>(std::floor(y));
  const float fx = x - xi, fy = y - yi;
  auto q = [](float t) { return t * t * t * (t * (t * 6 - 15) + 10); };
  auto lat = [&](int i, int j) {
    i = ((i % cells) + cells) % cells;
    j = ((j % cells) + cells) % cells;
    return hashUnit(key, static_cast<std::uint64_t>(j) * 65536u + static_cast<std::uint64_t>(i));
  };
  const float sx = q(fx), sy = q(fy);
  const float a = lat(xi, yi), b = lat(xi + 1, yi), c = lat(xi, yi + 1), d = lat(xi + 1, yi + 1);
  return (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy;
}

float fbm(float u, float v, int base_cells, int octaves, std::uint64_t key) {
  float sum = 0, amp = 0.5f, norm = 0;
  int cells = base_cells;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * (valueNoise(u, v, cells, key + 7919u * o) - 0.5f);
    norm += amp;
    amp *= 0.55f;
    cells *= 2;
  }
  return sum / norm;  // about [-0.5, 0.5]
}

void buildMips(MipTexture& t) {
  while (true) {
    const int n = t.size >> (t.numLevels() - 1);
    if (n <= 4) break;
    const auto& src = t.levels.back();
    const int m = n / 2;
    std::vector<float> dst(static_cast<std::size_t>(m) * m);
    for (int y = 0; y < m; ++y)
      for (int x = 0; x < m; ++x)
        dst[y * m + x] = 0.25f * (src[(2 * y) * n + 2 * x] + src[(2 * y) * n + 2 * x + 1] +
                                  src[(2 * y + 1) * n + 2 * x] + src[(2 * y + 1) * n + 2 * x + 1]);
    t.levels.push_back(std::move(dst));
  }
  t.inv_texel.clear();
  for (int l = 0; l < t.numLevels(); ++l) t.inv_texel.push_back(1.0f / (t.texel_m * static_cast<float>(1 << l)));
}

// Draws an oriented ellipse blob into a tileable texture with a shading function of the
// normalised position inside (ex, ey in [-1, 1]).
template <typename Fn>
void stamp(MipTexture& t, float cx_m, float cy_m, float rx_m, float ry_m, float ang, Fn&& shade) {
  const int n = t.size;
  const float r = std::max(rx_m, ry_m) * 1.6f / t.texel_m;
  const float px = cx_m / t.texel_m, py = cy_m / t.texel_m;
  const float ca = std::cos(ang), sa = std::sin(ang);
  auto& img = t.levels[0];
  for (int y = static_cast<int>(py - r); y <= static_cast<int>(py + r); ++y) {
    for (int x = static_cast<int>(px - r); x <= static_cast<int>(px + r); ++x) {
      const float dx = (x - px) * t.texel_m, dy = (y - py) * t.texel_m;
      const float ex = (ca * dx + sa * dy) / rx_m, ey = (-sa * dx + ca * dy) / ry_m;
      const int wx = ((x % n) + n) % n, wy = ((y % n) + n) % n;
      float& px_ref = img[static_cast<std::size_t>(wy) * n + wx];
      px_ref = shade(ex, ey, px_ref);
    }
  }
}

}  // namespace

Field::Field(const Scenario& sc, int furrow_min, int furrow_max) : sc_(sc) {
  const auto& f = sc.field;
  const double sp = f.row_spacing_m;
  // furrow k lies between rows k and k+1 (start_row_offset 0.5)
  row_min_ = furrow_min - f.rows_margin;
  row_max_ = furrow_max + 1 + f.rows_margin;
  const double L = f.row_length_m;
  ex0_ = -f.headland_m - f.edge_margin_m;
  ex1_ = L + f.headland_m + f.edge_margin_m;
  ey0_ = row_min_ * sp - f.edge_margin_m - 1.0;
  ey1_ = row_max_ * sp + f.edge_margin_m + 1.0;
  cell_m_ = 2.0;
  gx0_ = ex0_ - 1.0;
  gy0_ = ey0_ - 1.0;
  nx_ = static_cast<int>(std::ceil((ex1_ + 1.0 - gx0_) / cell_m_));
  ny_ = static_cast<int>(std::ceil((ey1_ + 1.0 - gy0_) / cell_m_));
  cells_.resize(static_cast<std::size_t>(nx_) * ny_);
  group_cells_.resize(static_cast<std::size_t>(nx_) * ny_);

  const std::uint64_t seed = sc.seed;
  Rng rng(seed, "field");
  // ---- soybean rows ----
  {
    const double n_rows = row_max_ - row_min_ + 1;
    quads_.reserve(static_cast<std::size_t>(n_rows * L / f.plant_spacing_m * (f.leaves_per_plant + 1) + 100000));
    plants_.reserve(static_cast<std::size_t>(n_rows * L / f.plant_spacing_m + 50000));
  }
  double h_sum = 0;
  std::size_t h_n = 0;
  for (int r = row_min_; r <= row_max_; ++r) {
    const double y = r * sp;
    const std::uint64_t row_key = Rng::hash(seed, static_cast<std::uint64_t>(r + 100000));
    const float row_vigour = hashUnit(row_key, 1);
    int idx = 0;
    const std::size_t row_first = plants_.size();
    for (double x = 0.5 * f.plant_spacing_m; x < L; x += f.plant_spacing_m, ++idx) {
      const std::uint64_t key = Rng::hash(row_key, static_cast<std::uint64_t>(idx));
      if (hashUnit(key, 2) < f.gap_probability) continue;
      // height: slow variation along the row (soil patches), row vigour, and per plant
      const float slow = valueNoise(static_cast<float>(x / 4096.0), static_cast<float>(r) / 512.0f, 512, seed + 11);
      const double u = std::clamp(0.25 + 0.45 * slow + 0.15 * row_vigour + 0.3 * hashUnit(key, 3), 0.0, 1.0);
      const double h = f.plant_height_min_m + (f.plant_height_max_m - f.plant_height_min_m) * u;
      const double jx = (hashUnit(key, 4) - 0.5) * 0.4 * f.plant_spacing_m;
      const double jy = (hashUnit(key, 5) - 0.5) * 0.05;
      addPlant(x + jx, y + jy, h, key, false);
      h_sum += h;
      ++h_n;
    }
    // distant blobs for groups of four consecutive plants
    for (std::size_t g = row_first; g < plants_.size(); g += 4) {
      const std::size_t e = std::min(plants_.size(), g + 4);
      Plant b = plants_[g];
      float xmin = 1e30f, xmax = -1e30f, hs = 0, as = 0;
      for (std::size_t k = g; k < e; ++k) {
        xmin = std::min(xmin, plants_[k].centre.x());
        xmax = std::max(xmax, plants_[k].centre.x());
        hs += plants_[k].height;
        as += plants_[k].blob_albedo;
      }
      const float cnt = static_cast<float>(e - g);
      b.height = hs / cnt;
      b.centre = Vec3<float>(0.5f * (xmin + xmax), static_cast<float>(y), 0.55f * b.height);
      b.blob_albedo = as / cnt;
      b.blob_w = static_cast<float>(0.5 * f.canopy_width_m);
      b.half_len = 0.5f * (xmax - xmin) + 0.5f * static_cast<float>(f.plant_spacing_m);
      b.blob_h = 0.5f * b.height;
      b.radius = b.blob_w + b.half_len + b.blob_h;
      b.count = 0;
      const int ci = static_cast<int>((b.centre.x() - gx0_) / cell_m_), cj = static_cast<int>((y - gy0_) / cell_m_);
      if (ci >= 0 && ci < nx_ && cj >= 0 && cj < ny_) {
        group_cells_[static_cast<std::size_t>(cj) * nx_ + ci].push_back(static_cast<std::uint32_t>(groups_.size()));
        groups_.push_back(b);
      }
    }
  }
  mean_h_ = h_n ? h_sum / h_n : 0.4;
  // ---- weeds between the rows and in the headlands ----
  const double area = (ex1_ - ex0_) * (ey1_ - ey0_);
  const int n_weeds = static_cast<int>(f.weed_density_per_m2 * area);
  for (int i = 0; i < n_weeds; ++i) {
    const double x = rng.uniform(ex0_ + 0.5, ex1_ - 0.5), y = rng.uniform(ey0_ + 0.5, ey1_ - 0.5);
    const double h = rng.uniform(0.04, 0.16);
    addPlant(x, y, h, Rng::hash(seed ^ 0x5eedULL, static_cast<std::uint64_t>(i)), true);
  }
  // ---- the edge ----
  if (f.edge == "trees") {
    int k = 0;
    auto line = [&](double xa, double ya, double xb, double yb) {
      const double len = std::hypot(xb - xa, yb - ya);
      for (double s = 0; s < len; s += f.tree_spacing_m * rng.uniform(0.7, 1.3)) {
        const double x = xa + (xb - xa) * s / len + rng.uniform(-1.0, 1.0);
        const double y = ya + (yb - ya) * s / len + rng.uniform(-1.0, 1.0);
        addTree(x, y, Rng::hash(seed ^ 0x7eeULL, static_cast<std::uint64_t>(k++)));
      }
    };
    const double m = 3.0;
    line(ex0_ - m, ey0_ - m, ex1_ + m, ey0_ - m);
    line(ex1_ + m, ey0_ - m, ex1_ + m, ey1_ + m);
    line(ex1_ + m, ey1_ + m, ex0_ - m, ey1_ + m);
    line(ex0_ - m, ey1_ + m, ex0_ - m, ey0_ - m);
  } else if (f.edge == "fence") {
    auto line = [&](double xa, double ya, double xb, double yb) {
      const double len = std::hypot(xb - xa, yb - ya);
      const int n = std::max(1, static_cast<int>(len / 3.0));
      for (int i = 0; i <= n; ++i) {
        const double x = xa + (xb - xa) * i / n, y = ya + (yb - ya) * i / n;
        addFencePost(x, y, 1.2 + rng.uniform(-0.05, 0.05));
        if (i < n) {
          const double x1 = xa + (xb - xa) * (i + 1) / n, y1 = ya + (yb - ya) * (i + 1) / n;
          for (const double z : {0.45, 0.8, 1.1}) addWire(x, y, x1, y1, z);
        }
      }
    };
    line(ex0_, ey0_, ex1_, ey0_);
    line(ex1_, ey0_, ex1_, ey1_);
    line(ex1_, ey1_, ex0_, ey1_);
    line(ex0_, ey1_, ex0_, ey0_);
  }

  // ---- soil textures ----
  // sun direction in the field frame (for the relief shading baked into the soil texture)
  const double az = sc.light.sun_azimuth_deg * M_PI / 180, el = sc.light.sun_elevation_deg * M_PI / 180;
  const double yaw_f = M_PI / 2 - sc.gnss.field_heading_deg * M_PI / 180;
  const double se = std::cos(el) * std::sin(az), sn = std::cos(el) * std::cos(az);
  const float lx = static_cast<float>(std::cos(-yaw_f) * se - std::sin(-yaw_f) * sn);
  const float ly = static_cast<float>(std::sin(-yaw_f) * se + std::cos(-yaw_f) * sn);
  const float lnorm = std::max(1e-3f, std::hypot(lx, ly));
  const float ldx = lx / lnorm, ldy = ly / lnorm;

  soil_fine_.size = 1024;
  soil_fine_.texel_m = 0.004f;
  soil_fine_.levels.assign(1, std::vector<float>(1024 * 1024));
  for (int y = 0; y < 1024; ++y)
    for (int x = 0; x < 1024; ++x) {
      const float u = x / 1024.0f, v = y / 1024.0f;
      const float n1 = fbm(u, v, 16, 6, seed + 101);
      const float grain = hashUnit(seed + 103, static_cast<std::uint64_t>(y) * 1024 + x) - 0.5f;
      soil_fine_.levels[0][static_cast<std::size_t>(y) * 1024 + x] = 1.0f + 0.55f * n1 + 0.10f * grain;
    }
  const double tile_area = std::pow(1024 * 0.004, 2);
  Rng tr(seed, "soil");
  auto relief = [&](float ex, float ey, float old, float strength) {
    const float r2 = ex * ex + ey * ey;
    if (r2 >= 1.0f) {
      // cast shadow opposite the sun
      const float sx = ex + ldx * 0.6f, sy = ey + ldy * 0.6f;
      if (sx * sx + sy * sy < 1.0f) return old * (1.0f - 0.35f * strength);
      return old;
    }
    const float nz = std::sqrt(1.0f - r2);
    const float lit = 0.55f + 0.45f * (ex * ldx + ey * ldy) / (1.0f + nz) * 2.0f;
    return old * (1.0f + strength * (lit - 0.55f)) * (1.0f + 0.1f * strength);
  };
  const int n_clods = static_cast<int>(f.clod_density_per_m2 * tile_area);
  for (int i = 0; i < n_clods; ++i) {
    const float rx = static_cast<float>(tr.uniform(0.008, 0.035));
    stamp(soil_fine_, tr.uniform(0, 4.096), tr.uniform(0, 4.096), rx, rx * tr.uniform(0.6, 1.0),
          tr.uniform(0, M_PI), [&](float ex, float ey, float old) { return relief(ex, ey, old, 0.9f); });
  }
  const int n_stones = static_cast<int>(f.stone_density_per_m2 * tile_area);
  for (int i = 0; i < n_stones; ++i) {
    const float rx = static_cast<float>(tr.uniform(0.006, 0.03));
    const float bright = static_cast<float>(tr.uniform(1.5, 2.3));
    stamp(soil_fine_, tr.uniform(0, 4.096), tr.uniform(0, 4.096), rx, rx * tr.uniform(0.5, 0.9),
          tr.uniform(0, M_PI), [&](float ex, float ey, float old) {
            const float r2 = ex * ex + ey * ey;
            if (r2 < 1.0f) return relief(ex, ey, bright, 1.0f);
            return relief(ex, ey, old, 1.0f);
          });
  }
  const int n_res = static_cast<int>(f.residue_density_per_m2 * tile_area);
  for (int i = 0; i < n_res; ++i) {
    const float len = static_cast<float>(tr.uniform(0.02, 0.08));
    const float w = static_cast<float>(tr.uniform(0.002, 0.004));
    const float bright = static_cast<float>(tr.uniform(1.6, 2.4));
    stamp(soil_fine_, tr.uniform(0, 4.096), tr.uniform(0, 4.096), len, w, tr.uniform(0, M_PI),
          [&](float ex, float ey, float old) {
            if (ex * ex + ey * ey < 1.0f) return bright * (0.85f + 0.15f * ex);
            return old;
          });
  }
  buildMips(soil_fine_);

  soil_coarse_.size = 512;
  soil_coarse_.texel_m = 0.025f;
  soil_coarse_.levels.assign(1, std::vector<float>(512 * 512));
  for (int y = 0; y < 512; ++y)
    for (int x = 0; x < 512; ++x) {
      const float u = x / 512.0f, v = y / 512.0f;
      soil_coarse_.levels[0][static_cast<std::size_t>(y) * 512 + x] =
          1.0f + 0.5f * fbm(u, v, 4, 7, seed + 201);
    }
  buildMips(soil_coarse_);

  clouds_.size = 256;
  clouds_.texel_m = 20.0f;
  clouds_.levels.assign(1, std::vector<float>(256 * 256));
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      clouds_.levels[0][static_cast<std::size_t>(y) * 256 + x] =
          0.5f + fbm(x / 256.0f, y / 256.0f, 4, 6, seed + 301);
  buildMips(clouds_);

  // distant tree line: 1024 azimuth bins, elevation 0.2°..1.6° with crowns
  horizon_.resize(1024);
  for (int i = 0; i < 1024; ++i) {
    const float u = i / 1024.0f;
    const float belt = valueNoise(u, 0.3f, 12, seed + 401);
    const float crowns = valueNoise(u, 0.7f, 256, seed + 402);
    const float e_deg = belt > 0.35f ? 0.5f + 1.3f * (belt - 0.35f) + 0.35f * crowns : 0.15f + 0.1f * crowns;
    horizon_[i] = e_deg * static_cast<float>(M_PI / 180);
  }
}

void Field::addPlant(double x, double y, double h, std::uint64_t key, bool weed) {
  const auto& f = sc_.field;
  const std::uint32_t first = static_cast<std::uint32_t>(quads_.size());
  Rng r(key, "plant");
  const double hmax = std::max(f.plant_height_max_m, 1e-3);
  const int n = weed ? 4 + static_cast<int>(r.uniform() * 5)
                     : std::max(3, static_cast<int>(std::lround(f.leaves_per_plant * (0.5 + 0.5 * h / hmax))));
  const double rad = weed ? 0.08 : 0.5 * f.canopy_width_m * (0.6 + 0.6 * h / hmax);
  const float albedo_plant = static_cast<float>(f.leaf_albedo * r.uniform(0.85, 1.15));
  for (int i = 0; i < n; ++i) {
    Quad q;
    const double phi = r.uniform(0, 2 * M_PI);
    const double zf = weed ? r.uniform(0.2, 1.0) : 0.35 + 0.65 * std::pow(r.uniform(), 0.7);
    const double rho = rad * std::sqrt(r.uniform()) * (weed ? 0.5 : (1.0 - 0.45 * zf * zf));
    const double len = (weed ? 0.6 : 0.5) * f.leaf_length_m * r.uniform(0.7, 1.3) * (weed ? 1.0 : (0.7 + 0.3 * h / hmax));
    const double tilt = weed ? r.uniform(0.4, 1.1) : r.uniform(-0.5, 0.35);  // leaf elevation
    const double out_x = std::cos(phi), out_y = std::sin(phi);
    const Vec3<double> dir(out_x * std::cos(tilt), out_y * std::cos(tilt), std::sin(tilt));
    Vec3<double> side(-out_y, out_x, 0.0);
    const double roll = r.uniform(-0.6, 0.6);
    side = (std::cos(roll) * side + std::sin(roll) * dir.cross(side)).normalized();
    const Vec3<double> centre(x + out_x * (rho + 0.6 * len), y + out_y * (rho + 0.6 * len), h * zf);
    q.c = centre.cast<float>();
    q.a = (dir * len).cast<float>();
    q.b = (side * len * (weed ? 0.18 : 0.62)).cast<float>();
    // leaves deep in the canopy receive less light (a cheap ambient occlusion)
    q.albedo = static_cast<float>(albedo_plant * r.uniform(0.8, 1.2) * (weed ? 1.0 : 0.45 + 0.55 * zf));
    q.shape = weed ? 3 : 0;
    quads_.push_back(q);
  }
  Plant p;
  p.centre = Vec3<float>(static_cast<float>(x), static_cast<float>(y), static_cast<float>(0.55 * h));
  p.radius = static_cast<float>(rad + 2 * f.leaf_length_m + 0.5 * h);
  p.height = static_cast<float>(h);
  p.first = first;
  p.count = static_cast<std::uint32_t>(n);
  p.blob_albedo = albedo_plant * 0.9f;
  p.blob_w = static_cast<float>(rad + 0.5 * f.leaf_length_m);
  p.blob_h = static_cast<float>(0.5 * h);
  const std::uint32_t id = static_cast<std::uint32_t>(plants_.size());
  plants_.push_back(p);
  const int ci = static_cast<int>((x - gx0_) / cell_m_), cj = static_cast<int>((y - gy0_) / cell_m_);
  if (ci >= 0 && ci < nx_ && cj >= 0 && cj < ny_) cells_[static_cast<std::size_t>(cj) * nx_ + ci].push_back(id);
}

void Field::addTree(double x, double y, std::uint64_t key) {
  Rng r(key, "tree");
  const double H = sc_.field.tree_height_m * r.uniform(0.7, 1.3);
  const std::uint32_t first = static_cast<std::uint32_t>(quads_.size());
  // trunk: two crossed rectangles
  for (int k = 0; k < 2; ++k) {
    Quad q;
    q.c = Vec3<float>(static_cast<float>(x), static_cast<float>(y), static_cast<float>(0.25 * H));
    q.a = k == 0 ? Vec3<float>(0.02f * static_cast<float>(H), 0, 0) : Vec3<float>(0, 0.02f * static_cast<float>(H), 0);
    q.b = Vec3<float>(0, 0, static_cast<float>(0.25 * H));
    q.albedo = 0.09f;
    q.shape = 2;
    quads_.push_back(q);
  }
  const int n = 80;
  const double crown_w = r.uniform(0.25, 0.4) * H, crown_h = r.uniform(0.25, 0.35) * H;
  for (int i = 0; i < n; ++i) {
    Quad q;
    Vec3<double> d(r.normal(), r.normal(), r.normal());
    d.normalize();
    const double rr = std::sqrt(r.uniform());  // denser towards the crown's surface
    const Vec3<double> c(x + d.x() * rr * crown_w, y + d.y() * rr * crown_w, 0.65 * H + d.z() * rr * crown_h);
    q.c = c.cast<float>();
    const float rad = static_cast<float>(r.uniform(0.04, 0.09) * H);
    q.a = Vec3<float>(rad, 0, 0);
    q.b = Vec3<float>(0, 0, rad);
    // upper crown brighter
    q.albedo = static_cast<float>(r.uniform(0.07, 0.12) * (1.0 + 0.6 * (d.z() * rr + 0.3)));
    q.shape = 1;
    quads_.push_back(q);
  }
  Plant p;
  p.centre = Vec3<float>(static_cast<float>(x), static_cast<float>(y), static_cast<float>(0.55 * H));
  p.radius = static_cast<float>(0.6 * H);
  p.height = static_cast<float>(H);
  p.first = first;
  p.count = static_cast<std::uint32_t>(quads_.size() - first);
  p.blob_albedo = 0.1f;
  edge_.push_back(static_cast<std::uint32_t>(plants_.size()));
  plants_.push_back(p);
}

void Field::addFencePost(double x, double y, double h) {
  const std::uint32_t first = static_cast<std::uint32_t>(quads_.size());
  for (int k = 0; k < 2; ++k) {
    Quad q;
    q.c = Vec3<float>(static_cast<float>(x), static_cast<float>(y), static_cast<float>(0.5 * h));
    q.a = k == 0 ? Vec3<float>(0.04f, 0, 0) : Vec3<float>(0, 0.04f, 0);
    q.b = Vec3<float>(0, 0, static_cast<float>(0.5 * h));
    q.albedo = 0.35f;
    q.shape = 2;
    quads_.push_back(q);
  }
  Plant p;
  p.centre = Vec3<float>(static_cast<float>(x), static_cast<float>(y), static_cast<float>(0.5 * h));
  p.radius = static_cast<float>(0.6 * h);
  p.height = static_cast<float>(h);
  p.first = first;
  p.count = 2;
  edge_.push_back(static_cast<std::uint32_t>(plants_.size()));
  plants_.push_back(p);
}

void Field::addWire(double x0, double y0, double x1, double y1, double z) {
  const std::uint32_t first = static_cast<std::uint32_t>(quads_.size());
  Quad q;
  q.c = Vec3<float>(static_cast<float>(0.5 * (x0 + x1)), static_cast<float>(0.5 * (y0 + y1)), static_cast<float>(z));
  q.a = Vec3<float>(static_cast<float>(0.5 * (x1 - x0)), static_cast<float>(0.5 * (y1 - y0)), 0);
  q.b = Vec3<float>(0, 0, 0.008f);
  q.albedo = 0.2f;
  q.shape = 2;
  quads_.push_back(q);
  Plant p;
  p.centre = q.c;
  p.radius = q.a.norm() + 0.05f;
  p.height = 0.02f;
  p.first = first;
  p.count = 1;
  edge_.push_back(static_cast<std::uint32_t>(plants_.size()));
  plants_.push_back(p);
}

}  // namespace furrow::sim
