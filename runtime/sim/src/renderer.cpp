#include "furrow/sim/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "furrow/sim/random.hpp"

namespace furrow::sim {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

inline float fastLog2(float x) {
  std::uint32_t b;
  std::memcpy(&b, &x, 4);
  const float e = static_cast<float>(static_cast<int>((b >> 23) & 255) - 128);
  b = (b & 0x007fffffu) | 0x3f800000u;
  float m;
  std::memcpy(&m, &b, 4);
  return e + m * (2.0f - 0.3333333f * m) - 0.6666667f;  // ≈ log2 within 0.01
}

inline int ifloor(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i) ? 1 : 0);
}
inline float fracRound(float x) {  // x - round(x)
  return x - static_cast<float>(ifloor(x + 0.5f));
}
// compact bump: 1 at 0, 0 beyond |x| = w (cheap stand-in for a Gaussian)
inline float bump(float x, float inv_w2) {
  const float t = 1.0f - x * x * inv_w2;
  return t > 0.0f ? t * t : 0.0f;
}

inline float bilinear(const MipTexture& t, int level, float x_m, float y_m) {
  const int n = t.size >> level;
  const float inv = t.inv_texel[static_cast<std::size_t>(level)];
  const float fx = x_m * inv - 0.5f, fy = y_m * inv - 0.5f;
  const int ix = ifloor(fx), iy = ifloor(fy);
  const float ax = fx - static_cast<float>(ix), ay = fy - static_cast<float>(iy);
  const int m = n - 1;
  const int x0 = ix & m, x1 = (ix + 1) & m, y0 = iy & m, y1 = (iy + 1) & m;
  const float* d = t.levels[level].data();
  const float a = d[y0 * n + x0], b = d[y0 * n + x1], c = d[y1 * n + x0], e = d[y1 * n + x1];
  const float top = a + (b - a) * ax, bot = c + (e - c) * ax;
  return top + (bot - top) * ay;
}

inline float trilinear(const MipTexture& t, float level, float x_m, float y_m) {
  const int maxl = t.numLevels() - 1;
  if (level <= 0.0f) return bilinear(t, 0, x_m, y_m);
  if (level >= static_cast<float>(maxl)) return bilinear(t, maxl, x_m, y_m);
  const int l0 = static_cast<int>(level);
  const float f = level - static_cast<float>(l0);
  const float a = bilinear(t, l0, x_m, y_m);
  const float b = bilinear(t, l0 + 1, x_m, y_m);
  return a + (b - a) * f;
}

inline float smoothstep(float a, float b, float x) {
  const float t = std::clamp((x - a) / (b - a), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace

Renderer::Renderer(const Field& field) : field_(field) {
  const auto& c = field.scenario().camera;
  w_ = c.width;
  h_ = c.height;
  fx_ = static_cast<float>(c.fx);
  fy_ = static_cast<float>(c.fy);
  cx_ = static_cast<float>(c.cx);
  cy_ = static_cast<float>(c.cy);
  const std::size_t n = static_cast<std::size_t>(w_) * h_;
  rad_.resize(n);
  z_.resize(n);
  acc_.resize(n);
  vignette_.resize(n);
  const float rmax2 = (cx_ * cx_ + cy_ * cy_) / (fx_ * fx_);
  for (int v = 0; v < h_; ++v)
    for (int u = 0; u < w_; ++u) {
      const float x = (u - cx_) / fx_, y = (v - cy_) / fy_;
      const float r2 = (x * x + y * y) / std::max(rmax2, 1e-6f);
      vignette_[static_cast<std::size_t>(v) * w_ + u] = 1.0f - static_cast<float>(c.vignetting) * r2;
    }
  // tone curve: linear radiance·gain in [0, 2) → grey level (gamma 2.2)
  lut_.resize(4097);
  for (int i = 0; i <= 4096; ++i) lut_[i] = 255.0f * std::pow(i / 2048.0f, 1.0f / 2.2f);
  // standard normal table for the sensor noise
  Rng g(field.scenario().seed, "pixel-noise-table");
  gauss_.resize(65536);
  for (auto& x : gauss_) x = static_cast<float>(g.normal());
  // sun direction in the field frame
  const auto& L = field.scenario().light;
  const double az = L.sun_azimuth_deg * M_PI / 180, el = L.sun_elevation_deg * M_PI / 180;
  const double yaw_f = M_PI / 2 - field.scenario().gnss.field_heading_deg * M_PI / 180;
  const double se = std::cos(el) * std::sin(az), sn = std::cos(el) * std::cos(az);
  sun_F_ = Vec3<float>(static_cast<float>(std::cos(yaw_f) * se + std::sin(yaw_f) * sn),
                       static_cast<float>(-std::sin(yaw_f) * se + std::cos(yaw_f) * sn),
                       static_cast<float>(std::sin(el)));
}

double Renderer::exposureGain(double t) const {
  const auto& L = field_.scenario().light;
  return L.exposure * (1.0 + L.exposure_variation * (0.6 * std::sin(2 * M_PI * t / 37.0 + 0.7) +
                                                      0.4 * std::sin(2 * M_PI * t / 11.3 + 2.1)));
}

float Renderer::cloudiness(double x_m, double y_m, double t_s, float level) const {
  const auto& L = field_.scenario().light;
  if (L.cloud_cover <= 0) return 0.0f;
  const double drift = L.cloud_speed_mps * t_s;
  const float c = trilinear(field_.cloudTexture(), level, static_cast<float>(x_m + drift),
                            static_cast<float>(y_m + 0.4 * drift));
  const float th = static_cast<float>(0.85 - 0.7 * L.cloud_cover);
  return smoothstep(th - 0.06f, th + 0.06f, c);
}

double Renderer::sunVisibility(double t) const {
  // the cloud layer (1500 m) where the sun's ray from the robot crosses it
  const double k = 1500.0 / std::max(0.05f, sun_F_.z());
  return 1.0 - 0.85 * cloudiness(sun_F_.x() * k, sun_F_.y() * k, t, 2.0f);
}

void Renderer::renderGround(const SE3<double>& T_F_C, double t_s, float sun_light) {
  const Scenario& sc = field_.scenario();
  const auto& F = sc.field;
  const Mat3<float> R = T_F_C.rotationMatrix().cast<float>();
  const Vec3<float> o = T_F_C.translation().cast<float>();
  const float sp = static_cast<float>(F.row_spacing_m);
  const float inv_sp = 1.0f / sp;
  const float L = static_cast<float>(F.row_length_m);
  const float y_rows0 = (field_.rowMin() - 0.5f) * sp, y_rows1 = (field_.rowMax() + 0.5f) * sp;
  const float ex0 = static_cast<float>(field_.edgeXmin()), ex1 = static_cast<float>(field_.edgeXmax());
  const float ey0 = static_cast<float>(field_.edgeYmin()), ey1 = static_cast<float>(field_.edgeYmax());
  const float hc = static_cast<float>(field_.meanPlantHeight());
  const float canopy_half = static_cast<float>(0.5 * F.canopy_width_m * 0.9);
  const float sun_z = std::max(0.05f, sun_F_.z());
  const float shadow_off = 0.7f * hc * sun_F_.y() / sun_z;  // canopy shadow shift across rows
  const float sun_ground = sun_light * sun_F_.z();
  const float amb = static_cast<float>(sc.light.ambient);
  const float soil_alb = static_cast<float>(F.soil_albedo);
  const float leaf_far = static_cast<float>(F.leaf_albedo) * (amb * 0.9f + 0.55f * sun_light);
  const float far_d = static_cast<float>(sc.camera.max_plant_distance_m);
  const int track_every = F.tyre_track_every_rows;
  const float fine_tex = field_.soilFine().texel_m, coarse_tex = field_.soilCoarse().texel_m;
  const auto& horizon = field_.horizon();
  const float lf_tex = fastLog2(fine_tex), lc_tex = fastLog2(coarse_tex);
  const int nc_lev = field_.soilCoarse().numLevels() - 1;
  const float inv_c2 = 1.0f / (canopy_half * canopy_half * 2.0f);
  const float inv_c2_far = inv_c2 / 1.4f;
  // sky colours
  const float sky_h = 0.86f, sky_z = 0.62f;
  const float haze_col = sky_h * 0.85f;
  for (int v = 0; v < h_; ++v) {
    const float yv = (static_cast<float>(v) - cy_) / fy_;
    // d_F(u) = c0 + u·cu
    const Vec3<float> cu = R.col(0) / fx_;
    const Vec3<float> c0 = R.col(0) * (-cx_ / fx_) + R.col(1) * yv + R.col(2);
    float* rad = rad_.data() + static_cast<std::size_t>(v) * w_;
    float* zb = z_.data() + static_cast<std::size_t>(v) * w_;
    for (int u = 0; u < w_; ++u) {
      const Vec3<float> d = c0 + cu * static_cast<float>(u);
      const float dn2 = d.squaredNorm();
      const float inv_dn = 1.0f / std::sqrt(dn2);
      const float dz_unit = d.z() * inv_dn;
      float lam = d.z() < -1e-6f ? -o.z() / d.z() : kInf;
      // the primitives are drawn first: shade the ground or sky only where nothing is in front
      if (zb[u] < kInf && lam >= zb[u]) continue;
      const float dist = lam * std::sqrt(dn2);
      if (lam == kInf || dist > 4000.0f) {
        if (zb[u] < kInf) continue;
        // sky: gradient, sun glow, clouds, distant tree line
        const float e = std::max(dz_unit, 0.0f);
        float sky = sky_h + (sky_z - sky_h) * std::sqrt(e);
        const float cs = (d.x() * sun_F_.x() + d.y() * sun_F_.y() + d.z() * sun_F_.z()) * inv_dn;
        if (cs > 0.8f) {
          const float g = (cs - 0.8f) * 5.0f;
          sky += 0.5f * g * g * g * g;
        }
        if (e > 0.01f) {
          const float k = 1500.0f / (dz_unit);
          const float cx = o.x() + d.x() * inv_dn * k, cy = o.y() + d.y() * inv_dn * k;
          const float lev = fastLog2(std::max(1.0f, k / (fx_ * 20.0f * e)));
          const float cl = cloudiness(cx, cy, t_s, lev);
          sky = sky + (1.0f - 0.2f * e - sky) * cl;
        }
        const float el = std::asin(std::clamp(dz_unit, -1.0f, 1.0f));
        if (el < 0.03f) {
          const float az = std::atan2(d.y(), d.x());
          const int bin = static_cast<int>((az + static_cast<float>(M_PI)) * (1024.0f / (2.0f * static_cast<float>(M_PI)))) & 1023;
          if (el < horizon[bin]) sky = 0.45f * haze_col + 0.55f * 0.1f * (amb + 0.5f * sun_light);
        }
        rad[u] = sky;
        zb[u] = kInf;
        continue;
      }
      const float x = o.x() + lam * d.x(), y = o.y() + lam * d.y();
      // mip level from the pixel footprint (geometric mean of the two axes)
      const float fp = lam * std::sqrt(dn2) / fx_;
      const float aniso = std::max(-dz_unit, 0.02f);
      const float lfp = fastLog2(fp) - 0.5f * fastLog2(aniso);
      const bool inside = x > ex0 && x < ex1 && y > ey0 && y < ey1;
      float alb;
      if (inside) {
        const float tf = trilinear(field_.soilFine(), lfp - lf_tex, x, y);
        // coarse texture on rotated coordinates breaks the tiling of the fine one
        const float xr = 0.8f * x - 0.6f * y, yr = 0.6f * x + 0.8f * y;
        const float tc = bilinear(field_.soilCoarse(), std::clamp(ifloor(lfp - lc_tex + 0.5f), 0, nc_lev), xr, yr);
        alb = soil_alb * tf * tc;
      } else {
        const float tc = bilinear(field_.soilCoarse(), std::clamp(ifloor(lfp - lc_tex + 1.5f), 0, nc_lev), x * 0.5f, y * 0.5f);
        alb = 0.24f * tc * (1.0f + 0.15f * std::sin(0.6f * y));  // neighbouring stubble field
      }
      float light = amb + sun_ground;
      if (inside && x > -0.3f && x < L + 0.3f && y > y_rows0 && y < y_rows1) {
        // rows: darker moist soil under the canopy and its shadow
        const float qy = y * inv_sp;
        const float dq = fracRound(qy) * sp;
        alb *= 1.0f - 0.45f * bump(dq, 40.0f);
        const float qs = (y + shadow_off) * inv_sp;
        const float ds = fracRound(qs) * sp;
        const float cov = bump(ds, inv_c2);
        light = amb + sun_ground * (1.0f - 0.75f * cov);
        if (track_every > 0) {
          // seeder tyre tracks in every N-th furrow, with tread marks
          const float fq = qy - 0.5f;
          const int furrow = ifloor(fq + 0.5f);
          if (furrow % track_every == 0) {
            const float dt = (fq - static_cast<float>(furrow)) * sp;
            const float tr = bump(dt, 90.0f);
            const float tread = fp < 0.02f ? 0.08f * std::sin(x * 52.0f + 8.0f * std::abs(dt)) : 0.0f;
            alb *= 1.0f - tr * (0.18f + tread);
          }
        }
        if (lam > far_d) {
          // distant canopy painted at mean canopy height (no 3-D plants there)
          const float lam_c = -(o.z() - 0.7f * hc) / d.z();
          const float yc = o.y() + lam_c * d.y(), xc = o.x() + lam_c * d.x();
          if (xc > 0.0f && xc < L) {
            const float qc = yc * inv_sp;
            const float dc = fracRound(qc) * sp;
            const float band = bump(dc, inv_c2_far);
            const float mean_cov = std::min(1.0f, 1.6f * canopy_half / sp);
            const float blur = std::clamp(fp / sp, 0.0f, 1.0f);
            const float cov_c = band + (mean_cov - band) * blur;
            rad[u] = alb * light + (leaf_far - alb * light) * cov_c;
            zb[u] = lam;
            continue;
          }
        }
      }
      float col = alb * light;
      if (dist > 150.0f) {
        const float hz = 1.0f - std::exp(-(dist - 150.0f) / 900.0f);
        col += (haze_col - col) * hz;
      }
      rad[u] = col;
      zb[u] = lam;
    }
  }
}

void Renderer::drawQuad(const Quad& q, const Mat3<float>& R_CF, const Vec3<float>& t_CF, float shade,
                        const Vec3<float>& a_ovr, const Vec3<float>& b_ovr, bool use_override) {
  const Vec3<float> C = R_CF * q.c + t_CF;
  const Vec3<float> A = R_CF * (use_override ? a_ovr : q.a);
  const Vec3<float> B = R_CF * (use_override ? b_ovr : q.b);
  constexpr float kNear = 0.05f;
  const float zmin = C.z() - std::abs(A.z()) - std::abs(B.z());
  if (zmin < kNear) return;
  // bounding box of the projected parallelogram
  float umin = 1e30f, umax = -1e30f, vmin = 1e30f, vmax = -1e30f;
  for (int i = 0; i < 4; ++i) {
    const Vec3<float> P = C + ((i & 1) ? A : Vec3<float>(-A)) + ((i & 2) ? B : Vec3<float>(-B));
    const float iz = 1.0f / P.z();
    const float pu = fx_ * P.x() * iz + cx_, pv = fy_ * P.y() * iz + cy_;
    umin = std::min(umin, pu);
    umax = std::max(umax, pu);
    vmin = std::min(vmin, pv);
    vmax = std::max(vmax, pv);
  }
  const int u0 = std::max(0, static_cast<int>(std::ceil(umin - 0.5f)));
  const int u1 = std::min(w_ - 1, static_cast<int>(std::floor(umax - 0.5f)) + 1);
  const int v0 = std::max(0, static_cast<int>(std::ceil(vmin - 0.5f)));
  const int v1 = std::min(h_ - 1, static_cast<int>(std::floor(vmax - 0.5f)) + 1);
  if (u0 > u1 || v0 > v1) return;
  const Vec3<float> n = A.cross(B);
  const float n2 = n.squaredNorm();
  if (n2 < 1e-20f) return;
  const float nC = n.dot(C);
  if (std::abs(nC) < 1e-9f * std::sqrt(n2)) return;  // seen edge-on
  const Vec3<float> ad = B.cross(n) / n2, bd = n.cross(A) / n2;  // dual basis
  const float aC = ad.dot(C), bC = bd.dot(C);
  const float inv_nC = 1.0f / nC, kInvNear = 1.0f / kNear;
  const int shape = q.shape;
  for (int v = v0; v <= v1; ++v) {
    const float yv = (static_cast<float>(v) - cy_) / fy_;
    const float xu0 = (static_cast<float>(u0) - cx_) / fx_, dxu = 1.0f / fx_;
    float nd = n.x() * xu0 + n.y() * yv + n.z();
    float sd = ad.x() * xu0 + ad.y() * yv + ad.z();
    float td = bd.x() * xu0 + bd.y() * yv + bd.z();
    const float dnd = n.x() * dxu, dsd = ad.x() * dxu, dtd = bd.x() * dxu;
    // Clip the row to the parallelogram: with k = u - u0, nd·s = S0 + S1·k and nd·t = T0 + T1·k
    // are linear, so |s| <= 1, |t| <= 1 and λ > 0 are five linear inequalities in k.
    const float sg = nC > 0.0f ? 1.0f : -1.0f;
    const float D0 = sg * nd, D1 = sg * dnd;
    const float S0 = nC * sd - aC * nd, S1 = nC * dsd - aC * dnd;
    const float T0 = nC * td - bC * nd, T1 = nC * dtd - bC * dnd;
    float klo = 0.0f, khi = static_cast<float>(u1 - u0);
    auto clip = [&](float g0, float g1) {  // g0 + g1·k <= 0
      if (g1 > 1e-12f) {
        khi = std::min(khi, -g0 / g1);
      } else if (g1 < -1e-12f) {
        klo = std::max(klo, -g0 / g1);
      } else if (g0 > 0.0f) {
        khi = -1.0f;
      }
    };
    clip(-D0, -D1);
    clip(S0 - D0, S1 - D1);
    clip(-S0 - D0, -S1 - D1);
    clip(T0 - D0, T1 - D1);
    clip(-T0 - D0, -T1 - D1);
    if (khi < klo) continue;
    // one pixel of margin each side: the exact per-pixel tests below decide
    const int ka = std::max(0, static_cast<int>(klo) - 1);
    const int kb = std::min(u1 - u0, static_cast<int>(khi) + 1);
    nd += dnd * static_cast<float>(ka);
    sd += dsd * static_cast<float>(ka);
    td += dtd * static_cast<float>(ka);
    float* rad = rad_.data() + static_cast<std::size_t>(v) * w_;
    float* zb = z_.data() + static_cast<std::size_t>(v) * w_;
    for (int u = u0 + ka; u <= u0 + kb; ++u, nd += dnd, sd += dsd, td += dtd) {
      // depth test on the inverse depth w = 1/λ (linear in u): no division for hidden pixels
      const float w = nd * inv_nC;
      if (w <= 0.0f || w * zb[u] <= 1.0f || w > kInvNear) continue;
      const float lam = 1.0f / w;
      const float s = lam * sd - aC, t = lam * td - bC;
      float val;
      switch (shape) {
        case 0: {  // soybean leaflet: pointed ellipse, midrib and side veins
          const float at = std::abs(t);
          const float lim = 1.0f - s * s;
          if (s < -1.0f || s > 1.0f || at > lim) continue;
          float m = 0.8f + 0.25f * (1.0f - at / std::max(lim, 1e-3f)) + 0.1f * s;
          if (at < 0.07f) m += 0.2f;
          const float vein = (s + 0.7f * at) * 3.5f + 4.0f;
          if (vein - static_cast<float>(static_cast<int>(vein)) < 0.12f) m += 0.1f;
          val = shade * m;
          break;
        }
        case 1: {  // foliage blob (billboard disc), lit from above
          const float r2 = s * s + t * t;
          if (r2 > 1.0f) continue;
          val = shade * (0.75f + 0.3f * t - 0.15f * r2);
          break;
        }
        case 2: {  // rectangle (trunks, posts, wires)
          if (std::abs(s) > 1.0f || std::abs(t) > 1.0f) continue;
          val = shade * (0.9f + 0.1f * s);
          break;
        }
        default: {  // narrow grass-like weed leaf
          const float lim = 1.0f - s * s;
          if (s < -1.0f || s > 1.0f || std::abs(t) > lim) continue;
          val = shade * (0.85f + 0.2f * s);
          break;
        }
      }
      zb[u] = lam;
      rad[u] = val;
    }
  }
}

void Renderer::renderRadiance(const SE3<double>& T_F_C, const Vec3<double>& rig_F, double t_s) {
  const Scenario& sc = field_.scenario();
  const float sun_vis = static_cast<float>(sunVisibility(t_s));
  const float sun_light = static_cast<float>(sc.light.sun_intensity) * sun_vis;
  const float amb = static_cast<float>(sc.light.ambient);

  const SE3<double> T_C_F = T_F_C.inverse();
  const Mat3<float> R_CF = T_C_F.rotationMatrix().cast<float>();
  const Vec3<float> t_CF = T_C_F.translation().cast<float>();
  const Vec3<float> o = T_F_C.translation().cast<float>();
  const Vec3<float> rig = rig_F.cast<float>();
  // frustum side planes (camera frame, inward normals)
  const float wl = cx_ / fx_, wr = (static_cast<float>(w_) - cx_) / fx_;
  const float ht = cy_ / fy_, hb = (static_cast<float>(h_) - cy_) / fy_;
  const Vec3<float> planes[4] = {Vec3<float>(1, 0, wl).normalized(), Vec3<float>(-1, 0, wr).normalized(),
                                 Vec3<float>(0, 1, ht).normalized(), Vec3<float>(0, -1, hb).normalized()};
  auto visible = [&](const Vec3<float>& p_c, float r) {
    if (p_c.z() < -r) return false;
    for (const auto& pl : planes)
      if (pl.dot(p_c) < -r) return false;
    return true;
  };
  const float far_d = static_cast<float>(sc.camera.max_plant_distance_m);
  // level of detail: all leaves, then a quarter of them (larger), then one blob per 4 plants
  const float lod_near = 7.0f, lod_mid = 14.0f;
  const auto& quads = field_.quads();
  const auto& plants = field_.plants();

  auto leafShade = [&](const Quad& q, const Vec3<float>& view_dir) {
    const Vec3<float> nrm = q.a.cross(q.b).normalized();
    const float ns = nrm.dot(sun_F_), nv = nrm.dot(view_dir);
    // two-sided leaves: lit side seen directly, otherwise light transmitted through the leaf
    const float direct = (ns * nv < 0.0f) ? std::abs(ns) : 0.3f * std::abs(ns);
    return q.albedo * (amb * (0.75f + 0.25f * std::abs(nrm.z())) + sun_light * direct);
  };
  auto drawBlob = [&](const Plant& p) {
    Vec3<float> view = p.centre - rig;
    Vec3<float> right(-view.y(), view.x(), 0.0f);
    const float rn = right.norm();
    if (rn < 1e-6f) return;
    right /= rn;
    right *= p.blob_w + p.half_len * std::abs(right.x());
    const Vec3<float> up(0, 0, p.blob_h);
    Quad q;
    q.c = p.centre;
    q.shape = 1;
    const float shade = p.blob_albedo * (amb + 0.6f * sun_light);
    drawQuad(q, R_CF, t_CF, shade, right, up, true);
  };
  auto drawPlant = [&](const Plant& p, bool edge) {
    const Vec3<float> p_c = R_CF * p.centre + t_CF;
    if (!visible(p_c, p.radius)) return;
    const float dist = (p.centre - o).norm();
    if (!edge && dist > lod_mid) return;  // drawn as part of a group blob
    std::uint32_t count = p.count;
    float scale = 1.0f;
    if (!edge && dist > lod_near) {
      count = std::max<std::uint32_t>(1, (p.count + 3) / 4);
      // fewer, larger leaves; 0.8 keeps the covered area (and overdraw) below the full plant's
      scale = 0.8f * std::sqrt(static_cast<float>(p.count) / static_cast<float>(count));
    }
    for (std::uint32_t i = 0; i < count; ++i) {
      const Quad& q = quads[p.first + i];
      if (q.shape == 1) {
        // billboard foliage disc facing the rig
        Vec3<float> view = q.c - rig;
        Vec3<float> right(-view.y(), view.x(), 0.0f);
        const float rn = right.norm();
        if (rn < 1e-6f) continue;
        const float r = q.a.x();
        right *= r / rn;
        const float shade = q.albedo * (amb + 0.6f * sun_light);
        drawQuad(q, R_CF, t_CF, shade, right, Vec3<float>(0, 0, r), true);
      } else if (q.shape == 2) {
        drawQuad(q, R_CF, t_CF, q.albedo * (amb + 0.5f * sun_light), q.a, q.b, false);
      } else {
        const Vec3<float> vd = (q.c - o).normalized();
        const float shade = leafShade(q, vd);
        if (scale != 1.0f)
          drawQuad(q, R_CF, t_CF, shade, q.a * scale, q.b * scale, true);
        else
          drawQuad(q, R_CF, t_CF, shade, q.a, q.b, false);
      }
    }
  };

  for (const std::uint32_t id : field_.edgeObjects()) drawPlant(plants[id], true);
  // grid cells near the camera
  const double cs = field_.cellSize();
  const int ci0 = std::max(0, static_cast<int>((o.x() - far_d - field_.x0()) / cs));
  const int ci1 = std::min(field_.cellsX() - 1, static_cast<int>((o.x() + far_d - field_.x0()) / cs));
  const int cj0 = std::max(0, static_cast<int>((o.y() - far_d - field_.y0()) / cs));
  const int cj1 = std::min(field_.cellsY() - 1, static_cast<int>((o.y() + far_d - field_.y0()) / cs));
  const float cell_r = static_cast<float>(cs * 0.7072 + 1.0);
  for (int j = cj0; j <= cj1; ++j)
    for (int i = ci0; i <= ci1; ++i) {
      const Vec3<float> cc(static_cast<float>(field_.x0() + (i + 0.5) * cs),
                           static_cast<float>(field_.y0() + (j + 0.5) * cs), 0.3f);
      if (!visible(R_CF * cc + t_CF, cell_r)) continue;
      const float dc = (cc - o).head<2>().norm();
      if (dc < lod_mid + cell_r)
        for (const std::uint32_t id : field_.cell(i, j)) drawPlant(plants[id], false);
      if (dc > lod_mid - cell_r)
        for (const std::uint32_t id : field_.groupCell(i, j)) {
          const Plant& g = field_.groups()[id];
          const float dist = (g.centre - o).norm();
          if (dist <= lod_mid || dist > far_d) continue;
          if (!visible(R_CF * g.centre + t_CF, g.radius)) continue;
          drawBlob(g);
        }
    }
  // the ground and the sky last, only where no primitive is nearer (saves their shading)
  renderGround(T_F_C, t_s, sun_light);
}

void Renderer::render(const std::vector<SE3<double>>& T_F_C, const Vec3<double>& rig_F, double t_s,
                      std::uint64_t noise_key, cv::Mat& image, cv::Mat* depth) {
  const std::size_t n = static_cast<std::size_t>(w_) * h_;
  const int k = static_cast<int>(T_F_C.size());
  if (k == 1) {
    std::fill(z_.begin(), z_.end(), kInf);
    renderRadiance(T_F_C[0], rig_F, t_s);
    if (depth) {
      depth->create(h_, w_, CV_32FC1);
      std::memcpy(depth->ptr<float>(), z_.data(), n * sizeof(float));
    }
  } else {
    std::fill(acc_.begin(), acc_.end(), 0.0f);
    for (int i = 0; i < k; ++i) {
      std::fill(z_.begin(), z_.end(), kInf);
      renderRadiance(T_F_C[static_cast<std::size_t>(i)], rig_F, t_s);
      if (depth && i == 0) {
        depth->create(h_, w_, CV_32FC1);
        std::memcpy(depth->ptr<float>(), z_.data(), n * sizeof(float));
      }
      for (std::size_t p = 0; p < n; ++p) acc_[p] += rad_[p];
    }
    const float inv = 1.0f / static_cast<float>(k);
    for (std::size_t p = 0; p < n; ++p) rad_[p] = acc_[p] * inv;
  }
  const float gain = static_cast<float>(exposureGain(t_s)) * 2048.0f;
  const float sigma = static_cast<float>(field_.scenario().camera.noise_sigma);
  image.create(h_, w_, CV_8UC1);
  for (int v = 0; v < h_; ++v) {
    std::uint64_t st = Rng::hash(noise_key, static_cast<std::uint64_t>(v));
    std::uint8_t* out = image.ptr<std::uint8_t>(v);
    const float* rad = rad_.data() + static_cast<std::size_t>(v) * w_;
    const float* vig = vignette_.data() + static_cast<std::size_t>(v) * w_;
    for (int u = 0; u < w_; ++u) {
      const float x = std::clamp(rad[u] * vig[u] * gain, 0.0f, 4096.0f);
      const int i0 = static_cast<int>(x);
      const float f = x - static_cast<float>(i0);
      const int i1 = std::min(i0 + 1, 4096);
      float g = lut_[i0] + (lut_[i1] - lut_[i0]) * f;
      // xorshift per pixel for the noise; photon noise grows with the signal
      st ^= st << 13;
      st ^= st >> 7;
      st ^= st << 17;
      g += sigma * (0.6f + 0.4f * g / 255.0f) * gauss_[st & 65535u];
      out[u] = static_cast<std::uint8_t>(std::clamp(g + 0.5f, 0.0f, 255.0f));
    }
  }
}

}  // namespace furrow::sim
