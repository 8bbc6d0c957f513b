#include "magist3r/net/codec.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "magist3r/util/check.h"

namespace magist3r::net {
namespace {

void CheckFinite(double v, const std::string& field) {
  MAGIST3R_REQUIRE(std::isfinite(v), field, ": must be finite, got ", v);
}

void EncodeCamera(const PinholeCamera& c, v1::Camera* out) {
  out->set_fx(c.fx);
  out->set_fy(c.fy);
  out->set_cx(c.cx);
  out->set_cy(c.cy);
  out->set_width(c.width);
  out->set_height(c.height);
}

PinholeCamera DecodeCamera(const v1::Camera& c, const std::string& field, const DecodeLimits& limits) {
  for (const auto& [v, name] : {std::pair{c.fx(), "fx"}, {c.fy(), "fy"}, {c.cx(), "cx"}, {c.cy(), "cy"}})
    CheckFinite(v, field + "." + name);
  MAGIST3R_REQUIRE(c.fx() > 0 && c.fy() > 0, field, ": focal lengths must be > 0, got fx ", c.fx(), ", fy ", c.fy());
  MAGIST3R_REQUIRE(c.width() >= 1 && c.width() <= limits.max_image_side && c.height() >= 1 &&
                       c.height() <= limits.max_image_side,
                   field, ": image size must be in [1, ", limits.max_image_side, "], got ", c.width(), "x", c.height());
  return PinholeCamera(c.fx(), c.fy(), c.cx(), c.cy(), c.width(), c.height());
}

void EncodeRigid(const Eigen::Quaterniond& q, const Eigen::Vector3d& t, v1::Rigid* out) {
  out->set_qw(q.w());
  out->set_qx(q.x());
  out->set_qy(q.y());
  out->set_qz(q.z());
  out->set_tx(t.x());
  out->set_ty(t.y());
  out->set_tz(t.z());
}

Rigid3d DecodeRigid(const v1::Rigid& r, const std::string& field) {
  const double v[7] = {r.qw(), r.qx(), r.qy(), r.qz(), r.tx(), r.ty(), r.tz()};
  for (double x : v) CheckFinite(x, field);
  const Eigen::Quaterniond q(r.qw(), r.qx(), r.qy(), r.qz());
  MAGIST3R_REQUIRE(std::abs(q.norm() - 1.0) < 1e-3, field, ": the rotation must be a unit quaternion, its norm is ",
                   q.norm());
  return Rigid3d(q, Eigen::Vector3d(r.tx(), r.ty(), r.tz()));
}

void EncodeSim(const Sim3d& s, v1::Sim* out) {
  out->set_scale(s.scale);
  EncodeRigid(s.rotation, s.translation, out->mutable_rigid());
}

Sim3d DecodeSim(const v1::Sim& s, const std::string& field) {
  MAGIST3R_REQUIRE(std::isfinite(s.scale()) && s.scale() > 0, field, ".scale: must be finite and > 0, got ", s.scale());
  const Rigid3d r = DecodeRigid(s.rigid(), field + ".rigid");
  return Sim3d(s.scale(), r.rotation, r.translation);
}

template <typename Image, typename Out>
void EncodeImage(const Image& im, Out* out) {
  out->set_width(im.width);
  out->set_height(im.height);
  out->set_channels(im.channels);
  if constexpr (std::is_same_v<Out, v1::ByteImage>)
    out->set_data(std::string(im.data.begin(), im.data.end()));
  else
    out->mutable_data()->Add(im.data.begin(), im.data.end());
}

// An empty image (0 x 0) is allowed: the field was not sent.
template <typename T, typename In>
Image<T> DecodeImage(const In& in, const std::string& field, const DecodeLimits& limits) {
  Image<T> im;
  if (in.width() == 0 && in.height() == 0 && in.data().empty()) return im;
  MAGIST3R_REQUIRE(in.width() >= 1 && in.width() <= limits.max_image_side && in.height() >= 1 &&
                       in.height() <= limits.max_image_side && in.channels() >= 1 && in.channels() <= 4,
                   field, ": size must be in [1, ", limits.max_image_side, "] with 1-4 channels, got ", in.width(), "x",
                   in.height(), "x", in.channels());
  const std::size_t n = static_cast<std::size_t>(in.width()) * in.height() * in.channels();
  MAGIST3R_REQUIRE(static_cast<std::size_t>(in.data().size()) == n, field, ": ", in.width(), "x", in.height(), "x",
                   in.channels(), " needs ", n, " values, got ", in.data().size());
  im.width = in.width();
  im.height = in.height();
  im.channels = in.channels();
  im.data.assign(in.data().begin(), in.data().end());
  return im;
}

void EncodePoints(const std::vector<Eigen::Vector3f>& points, google::protobuf::RepeatedField<float>* out) {
  out->Reserve(static_cast<int>(points.size() * 3));
  for (const Eigen::Vector3f& p : points) {
    out->Add(p.x());
    out->Add(p.y());
    out->Add(p.z());
  }
}

std::vector<Eigen::Vector3f> DecodePoints(const google::protobuf::RepeatedField<float>& in, const std::string& field,
                                          bool allow_nan, std::int64_t max_points) {
  MAGIST3R_REQUIRE(in.size() % 3 == 0, field, ": x y z per point, got ", in.size(), " values (not a multiple of 3)");
  MAGIST3R_REQUIRE(in.size() / 3 <= max_points, field, ": at most ", max_points, " points, got ", in.size() / 3);
  std::vector<Eigen::Vector3f> out(in.size() / 3);
  for (int i = 0; i < in.size(); ++i) {
    const float v = in.Get(i);
    MAGIST3R_REQUIRE(std::isfinite(v) || (allow_nan && std::isnan(v)), field, "[", i / 3, "]: must be ",
                     allow_nan ? "finite or NaN" : "finite", ", got ", v);
    out[i / 3][i % 3] = v;
  }
  return out;
}

void CheckFiniteValues(const google::protobuf::RepeatedField<float>& in, const std::string& field) {
  for (int i = 0; i < in.size(); ++i)
    MAGIST3R_REQUIRE(std::isfinite(in.Get(i)), field, "[", i, "]: must be finite, got ", in.Get(i));
}

// Unsigned 16-bit steps, little endian.
void PutU16(std::string* out, double v) {
  const auto q = static_cast<std::uint16_t>(std::clamp(std::lround(v), 0L, 65535L));
  out->push_back(static_cast<char>(q & 0xff));
  out->push_back(static_cast<char>(q >> 8));
}
double GetU16(const std::string& in, std::size_t i) {
  return static_cast<unsigned char>(in[2 * i]) | (static_cast<unsigned>(static_cast<unsigned char>(in[2 * i + 1])) << 8);
}

void EncodeQuantisedPoints(const PointCloud& c, v1::Submap* out) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Eigen::Vector3f& p : c.points) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  const double step = std::max((hi - lo).maxCoeff() / 65535.0, 1e-12);
  for (int a = 0; a < 3; ++a) out->add_points_origin(lo[a]);
  out->set_points_step(step);
  std::string q;
  q.reserve(c.size() * 6);
  for (const Eigen::Vector3f& p : c.points)
    for (int a = 0; a < 3; ++a) PutU16(&q, (p[a] - lo[a]) / step);
  out->set_points_q16(std::move(q));
  if (!c.HasConfidence()) return;
  const auto [mn, mx] = std::minmax_element(c.confidence.begin(), c.confidence.end());
  const double cstep = std::max((static_cast<double>(*mx) - *mn) / 65535.0, 1e-12);
  out->set_confidence_min(*mn);
  out->set_confidence_step(cstep);
  std::string cq;
  cq.reserve(c.size() * 2);
  for (float v : c.confidence) PutU16(&cq, (v - *mn) / cstep);
  out->set_confidence_q16(std::move(cq));
}

// Code 0 = no depth (0 or not finite), else 1 + steps of depth_step above
// depth_min.
void EncodeQuantisedDepth(const DepthImage& depth, v1::DenseFrame* out) {
  double lo = std::numeric_limits<double>::max(), hi = 0;
  for (float v : depth.data)
    if (std::isfinite(v) && v > 0) {
      lo = std::min<double>(lo, v);
      hi = std::max<double>(hi, v);
    }
  if (hi == 0) lo = 0;
  const double step = std::max((hi - lo) / 65534.0, 1e-12);
  v1::FloatImage* im = out->mutable_depth();
  im->set_width(depth.width);
  im->set_height(depth.height);
  im->set_channels(depth.channels);
  out->set_depth_min(lo);
  out->set_depth_step(step);
  std::string q;
  q.reserve(depth.data.size() * 2);
  for (float v : depth.data) PutU16(&q, std::isfinite(v) && v > 0 ? 1.0 + (v - lo) / step : 0.0);
  out->set_depth_q16(std::move(q));
}

// The inverse of EncodeQuantisedDepth, every field checked.
DepthImage DecodeQuantisedDepth(const v1::DenseFrame& d, const std::string& field, const DecodeLimits& limits) {
  MAGIST3R_REQUIRE(d.depth().data().empty(), field, ".depth_q16: goes instead of depth.data, not with it");
  MAGIST3R_REQUIRE(d.depth().channels() == 1, field, ".depth: 1 channel, got ", d.depth().channels());
  MAGIST3R_REQUIRE(d.depth().width() >= 1 && d.depth().width() <= limits.max_image_side && d.depth().height() >= 1 &&
                       d.depth().height() <= limits.max_image_side,
                   field, ".depth: size must be in [1, ", limits.max_image_side, "], got ", d.depth().width(), "x",
                   d.depth().height());
  const std::size_t n = static_cast<std::size_t>(d.depth().width()) * d.depth().height();
  MAGIST3R_REQUIRE(d.depth_q16().size() == 2 * n, field, ".depth_q16: 2 bytes per pixel (", 2 * n, "), got ",
                   d.depth_q16().size());
  MAGIST3R_REQUIRE(std::isfinite(d.depth_min()) && d.depth_min() >= 0 && std::isfinite(d.depth_step()) &&
                       d.depth_step() > 0,
                   field, ".depth_min and depth_step: must be finite, >= 0 and > 0, got ", d.depth_min(), " and ",
                   d.depth_step());
  DepthImage depth(d.depth().width(), d.depth().height(), 1, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    const double code = GetU16(d.depth_q16(), i);
    if (code > 0) depth.data[i] = static_cast<float>(d.depth_min() + (code - 1) * d.depth_step());
  }
  return depth;
}

void EncodeSubmap(const Submap& s, v1::Submap* out, const EncodeOptions& options) {
  out->set_id(s.id);
  out->set_window_index(s.window_index);
  out->set_metric_scale(s.metric_scale);
  for (const SubmapFrame& f : s.frames) {
    v1::Frame* o = out->add_frames();
    o->set_frame(f.frame);
    o->set_timestamp(f.timestamp);
    EncodeCamera(f.camera, o->mutable_camera());
    EncodeRigid(f.submap_from_cam.rotation, f.submap_from_cam.translation, o->mutable_submap_from_cam());
  }
  out->set_keyframe(s.keyframe);
  out->set_shared_with_previous(s.shared_with_previous);
  if (options.quantise_points && !s.points.empty()) {
    EncodeQuantisedPoints(s.points, out);
  } else {
    EncodePoints(s.points.points, out->mutable_points());
    out->mutable_confidence()->Add(s.points.confidence.begin(), s.points.confidence.end());
  }
  std::string colors;
  colors.reserve(s.points.colors.size() * 3);
  for (const Color3u8& c : s.points.colors) colors.append(reinterpret_cast<const char*>(c.data()), 3);
  out->set_colors(std::move(colors));
  out->set_voxel_size(s.voxel_size);
  out->set_median_depth(s.median_depth);
  out->set_confidence_threshold(s.confidence_threshold);
  for (const DenseFrame& d : s.dense) {
    v1::DenseFrame* o = out->add_dense();
    o->set_frame(d.frame);
    EncodeCamera(d.camera, o->mutable_camera());
    EncodeRigid(d.submap_from_cam.rotation, d.submap_from_cam.translation, o->mutable_submap_from_cam());
    if (options.quantise_points && !d.depth.empty()) {
      EncodeQuantisedDepth(d.depth, o);
    } else {
      EncodeImage(d.depth, o->mutable_depth());
    }
    EncodeImage(d.confidence, o->mutable_confidence());
    EncodeImage(d.rgb, o->mutable_rgb());
    EncodePoints(d.point_map, o->mutable_point_map());
  }
  for (const FeatureTensor& t : s.keyframe_features) {
    v1::Tensor* o = out->add_keyframe_features();
    o->set_name(t.name);
    o->mutable_shape()->Add(t.shape.begin(), t.shape.end());
    o->mutable_data()->Add(t.data.begin(), t.data.end());
  }
}

Submap DecodeSubmap(const v1::Submap& in, const std::string& agent, const DecodeLimits& limits) {
  Submap s;
  s.agent = agent;
  MAGIST3R_REQUIRE(in.id() >= 0, "submap.id: must be >= 0, got ", in.id());
  s.id = in.id();
  s.window_index = in.window_index();
  s.metric_scale = in.metric_scale();
  MAGIST3R_REQUIRE(in.frames_size() >= 1 && in.frames_size() <= limits.max_frames, "submap.frames: 1 to ",
                   limits.max_frames, " frames, got ", in.frames_size());
  for (int i = 0; i < in.frames_size(); ++i) {
    const v1::Frame& f = in.frames(i);
    const std::string field = StrCat("submap.frames[", i, "]");
    SubmapFrame o;
    MAGIST3R_REQUIRE(f.frame() >= 0, field, ".frame: must be >= 0, got ", f.frame());
    MAGIST3R_REQUIRE(i == 0 || f.frame() > s.frames.back().frame, field, ".frame: frames must be in increasing order, ",
                     f.frame(), " follows ", i > 0 ? s.frames.back().frame : 0);
    o.frame = f.frame();
    CheckFinite(f.timestamp(), field + ".timestamp");
    o.timestamp = f.timestamp();
    o.camera = DecodeCamera(f.camera(), field + ".camera", limits);
    o.submap_from_cam = DecodeRigid(f.submap_from_cam(), field + ".submap_from_cam");
    s.frames.push_back(o);
  }
  MAGIST3R_REQUIRE(in.keyframe() >= 0 && in.keyframe() < in.frames_size(), "submap.keyframe: must index one of the ",
                   in.frames_size(), " frames, got ", in.keyframe());
  s.keyframe = in.keyframe();
  MAGIST3R_REQUIRE(in.shared_with_previous() >= 0 && in.shared_with_previous() <= in.frames_size(),
                   "submap.shared_with_previous: must be in [0, ", in.frames_size(), "], got ",
                   in.shared_with_previous());
  s.shared_with_previous = in.shared_with_previous();
  if (!in.points_q16().empty()) {
    MAGIST3R_REQUIRE(in.points().empty() && in.confidence().empty(), "submap.points_q16: goes instead of "
                     "submap.points and submap.confidence, not with them");
    MAGIST3R_REQUIRE(in.points_q16().size() % 6 == 0, "submap.points_q16: 6 bytes per point, got ",
                     in.points_q16().size(), " bytes");
    const std::size_t m = in.points_q16().size() / 6;
    MAGIST3R_REQUIRE(static_cast<std::int64_t>(m) <= limits.max_points, "submap.points_q16: at most ",
                     limits.max_points, " points, got ", m);
    MAGIST3R_REQUIRE(in.points_origin_size() == 3, "submap.points_origin: x y z, got ", in.points_origin_size(),
                     " values");
    for (int a = 0; a < 3; ++a) CheckFinite(in.points_origin(a), "submap.points_origin");
    MAGIST3R_REQUIRE(std::isfinite(in.points_step()) && in.points_step() > 0, "submap.points_step: must be finite "
                     "and > 0, got ", in.points_step());
    s.points.points.reserve(m);
    for (std::size_t i = 0; i < m; ++i) {
      Eigen::Vector3f p;
      for (int a = 0; a < 3; ++a) p[a] = static_cast<float>(in.points_origin(a) + in.points_step() * GetU16(in.points_q16(), 3 * i + a));
      MAGIST3R_REQUIRE(p.allFinite(), "submap.points_q16: point ", i, " is not finite (origin and step too large)");
      s.points.points.push_back(p);
    }
    if (!in.confidence_q16().empty()) {
      MAGIST3R_REQUIRE(in.confidence_q16().size() == 2 * m, "submap.confidence_q16: 2 bytes per point (", 2 * m,
                       "), got ", in.confidence_q16().size());
      MAGIST3R_REQUIRE(std::isfinite(in.confidence_min()) && std::isfinite(in.confidence_step()) &&
                           in.confidence_step() >= 0,
                       "submap.confidence_min / confidence_step: must be finite (step >= 0), got ", in.confidence_min(),
                       " / ", in.confidence_step());
      for (std::size_t i = 0; i < m; ++i)
        s.points.confidence.push_back(
            static_cast<float>(in.confidence_min() + in.confidence_step() * GetU16(in.confidence_q16(), i)));
    }
  } else {
    s.points.points = DecodePoints(in.points(), "submap.points", false, limits.max_points);
  }
  const std::size_t n = s.points.points.size();
  MAGIST3R_REQUIRE(in.colors().empty() || in.colors().size() == 3 * n, "submap.colors: R G B for each of the ", n,
                   " points (", 3 * n, " bytes) or none, got ", in.colors().size(), " bytes");
  for (std::size_t i = 0; i < in.colors().size() / 3; ++i)
    s.points.colors.emplace_back(static_cast<std::uint8_t>(in.colors()[3 * i]),
                               static_cast<std::uint8_t>(in.colors()[3 * i + 1]),
                               static_cast<std::uint8_t>(in.colors()[3 * i + 2]));
  if (in.points_q16().empty()) {
    MAGIST3R_REQUIRE(in.confidence().empty() || static_cast<std::size_t>(in.confidence_size()) == n,
                     "submap.confidence: one per point (", n, ") or none, got ", in.confidence_size());
    CheckFiniteValues(in.confidence(), "submap.confidence");
    s.points.confidence.assign(in.confidence().begin(), in.confidence().end());
  }
  for (const auto& [v, name] : {std::pair{in.voxel_size(), "submap.voxel_size"},
                                {in.median_depth(), "submap.median_depth"},
                                {in.confidence_threshold(), "submap.confidence_threshold"}})
    CheckFinite(v, name);
  MAGIST3R_REQUIRE(in.voxel_size() >= 0 && in.median_depth() >= 0, "submap.voxel_size and submap.median_depth: must be "
                   ">= 0, got ", in.voxel_size(), " and ", in.median_depth());
  s.voxel_size = in.voxel_size();
  s.median_depth = in.median_depth();
  s.confidence_threshold = in.confidence_threshold();
  for (int i = 0; i < in.dense_size(); ++i) {
    const v1::DenseFrame& d = in.dense(i);
    const std::string field = StrCat("submap.dense[", i, "]");
    DenseFrame o;
    o.frame = d.frame();
    bool known = false;
    for (const SubmapFrame& f : s.frames) known = known || f.frame == d.frame();
    MAGIST3R_REQUIRE(known, field, ".frame: ", d.frame(), " is not a frame of the submap");
    o.camera = DecodeCamera(d.camera(), field + ".camera", limits);
    o.submap_from_cam = DecodeRigid(d.submap_from_cam(), field + ".submap_from_cam");
    o.depth = d.depth_q16().empty() ? DecodeImage<float>(d.depth(), field + ".depth", limits)
                                    : DecodeQuantisedDepth(d, field, limits);
    o.confidence = DecodeImage<float>(d.confidence(), field + ".confidence", limits);
    o.rgb = DecodeImage<std::uint8_t>(d.rgb(), field + ".rgb", limits);
    const std::size_t pixels = static_cast<std::size_t>(o.camera.width) * o.camera.height;
    for (const auto& [im_w, im_h, im_c, name] :
         {std::tuple{o.depth.width, o.depth.height, o.depth.channels, "depth"},
          {o.confidence.width, o.confidence.height, o.confidence.channels, "confidence"},
          {o.rgb.width, o.rgb.height, o.rgb.channels, "rgb"}}) {
      if (im_w == 0) continue;
      MAGIST3R_REQUIRE(im_w == o.camera.width && im_h == o.camera.height, field, ".", name, ": ", im_w, "x", im_h,
                       " does not match the camera's ", o.camera.width, "x", o.camera.height);
      MAGIST3R_REQUIRE(im_c == (std::string(name) == "rgb" ? 3 : 1), field, ".", name, ": wrong channel count ", im_c);
    }
    for (float v : o.depth.data)
      MAGIST3R_REQUIRE(std::isfinite(v) && v >= 0, field, ".depth: values must be finite and >= 0, got ", v);
    for (float v : o.confidence.data) MAGIST3R_REQUIRE(std::isfinite(v), field, ".confidence: must be finite, got ", v);
    o.point_map = DecodePoints(d.point_map(), field + ".point_map", true, limits.max_points);
    MAGIST3R_REQUIRE(o.point_map.empty() || o.point_map.size() == pixels, field, ".point_map: one point per pixel (",
                     pixels, ") or none, got ", o.point_map.size());
    s.dense.push_back(std::move(o));
  }
  for (int i = 0; i < in.keyframe_features_size(); ++i) {
    const v1::Tensor& t = in.keyframe_features(i);
    const std::string field = StrCat("submap.keyframe_features[", i, "]");
    FeatureTensor o;
    o.name = t.name();
    std::int64_t count = 1;
    MAGIST3R_REQUIRE(t.shape_size() >= 1 && t.shape_size() <= 8, field, ".shape: 1 to 8 dimensions, got ",
                     t.shape_size());
    for (std::int64_t d : t.shape()) {
      MAGIST3R_REQUIRE(d >= 0 && d <= limits.max_tensor_values, field, ".shape: dimensions must be in [0, ",
                       limits.max_tensor_values, "], got ", d);
      count *= d;
      MAGIST3R_REQUIRE(count <= limits.max_tensor_values, field, ".shape: more than ", limits.max_tensor_values,
                       " values");
    }
    MAGIST3R_REQUIRE(count == t.data_size(), field, ".data: the shape needs ", count, " values, got ", t.data_size());
    CheckFiniteValues(t.data(), field + ".data");
    o.shape.assign(t.shape().begin(), t.shape().end());
    o.data.assign(t.data().begin(), t.data().end());
    s.keyframe_features.push_back(std::move(o));
  }
  return s;
}

void EncodeFeatures(const KeyframeFeatures& f, v1::KeyframeFeatures* out) {
  EncodeCamera(f.camera, out->mutable_camera());
  EncodeRigid(f.submap_from_cam.rotation, f.submap_from_cam.translation, out->mutable_submap_from_cam());
  for (const Eigen::Vector2f& k : f.orb.keypoints) {
    out->add_keypoints(k.x());
    out->add_keypoints(k.y());
  }
  out->mutable_sizes()->Add(f.orb.sizes.begin(), f.orb.sizes.end());
  for (const OrbDescriptor& d : f.orb.descriptors) out->mutable_descriptors()->Add(d.begin(), d.end());
  EncodePoints(f.points, out->mutable_points());
  out->set_median_depth(f.median_depth);
  EncodeImage(f.coarse_depth, out->mutable_coarse_depth());
  EncodeCamera(f.coarse_camera, out->mutable_coarse_camera());
  out->set_metric_scale(f.metric_scale);
  for (const KeyframeFeatures& v : f.other_views) EncodeFeatures(v, out->add_other_views());
}

KeyframeFeatures DecodeFeatures(const v1::KeyframeFeatures& in, const DecodeLimits& limits) {
  KeyframeFeatures f;
  f.camera = DecodeCamera(in.camera(), "features.camera", limits);
  f.submap_from_cam = DecodeRigid(in.submap_from_cam(), "features.submap_from_cam");
  MAGIST3R_REQUIRE(in.keypoints_size() % 2 == 0, "features.keypoints: u v per keypoint, got ", in.keypoints_size(),
                   " values");
  const int n = in.keypoints_size() / 2;
  MAGIST3R_REQUIRE(n <= limits.max_keypoints, "features.keypoints: at most ", limits.max_keypoints, ", got ", n);
  MAGIST3R_REQUIRE(in.sizes_size() == n, "features.sizes: one per keypoint (", n, "), got ", in.sizes_size());
  MAGIST3R_REQUIRE(in.descriptors_size() == 4 * n, "features.descriptors: 4 words per keypoint (", 4 * n, "), got ",
                   in.descriptors_size());
  CheckFiniteValues(in.keypoints(), "features.keypoints");
  CheckFiniteValues(in.sizes(), "features.sizes");
  for (int i = 0; i < n; ++i) {
    f.orb.keypoints.emplace_back(in.keypoints(2 * i), in.keypoints(2 * i + 1));
    f.orb.sizes.push_back(in.sizes(i));
    OrbDescriptor d;
    for (int w = 0; w < 4; ++w) d[w] = in.descriptors(4 * i + w);
    f.orb.descriptors.push_back(d);
  }
  f.points = DecodePoints(in.points(), "features.points", true, limits.max_keypoints);
  MAGIST3R_REQUIRE(static_cast<int>(f.points.size()) == n, "features.points: one per keypoint (", n, "), got ",
                   f.points.size());
  MAGIST3R_REQUIRE(std::isfinite(in.median_depth()) && in.median_depth() >= 0,
                   "features.median_depth: must be finite and >= 0, got ", in.median_depth());
  f.median_depth = in.median_depth();
  f.coarse_depth = DecodeImage<float>(in.coarse_depth(), "features.coarse_depth", limits);
  if (!f.coarse_depth.empty()) {
    f.coarse_camera = DecodeCamera(in.coarse_camera(), "features.coarse_camera", limits);
    MAGIST3R_REQUIRE(f.coarse_depth.width == f.coarse_camera.width && f.coarse_depth.height == f.coarse_camera.height &&
                         f.coarse_depth.channels == 1,
                     "features.coarse_depth: ", f.coarse_depth.width, "x", f.coarse_depth.height, "x",
                     f.coarse_depth.channels, " does not match features.coarse_camera ", f.coarse_camera.width, "x",
                     f.coarse_camera.height);
    for (float v : f.coarse_depth.data)
      MAGIST3R_REQUIRE(std::isfinite(v) && v >= 0, "features.coarse_depth: values must be finite and >= 0, got ", v);
  }
  f.metric_scale = in.metric_scale();
  MAGIST3R_REQUIRE(in.other_views_size() <= 7, "features.other_views: at most 7 (8 views a submap), got ",
                   in.other_views_size());
  for (int i = 0; i < in.other_views_size(); ++i) {
    const v1::KeyframeFeatures& v = in.other_views(i);
    MAGIST3R_REQUIRE(v.other_views_size() == 0, "features.other_views[", i, "]: a view has no other views of its own");
    MAGIST3R_REQUIRE(v.metric_scale() == in.metric_scale(), "features.other_views[", i,
                     "].metric_scale: must equal the keyframe's");
    try {
      f.other_views.push_back(DecodeFeatures(v, limits));
    } catch (const Error& e) {
      throw Error(StrCat("features.other_views[", i, "]: ", e.what()));
    }
  }
  return f;
}

}  // namespace

void CheckAgentName(const std::string& agent, const std::string& field) {
  MAGIST3R_REQUIRE(!agent.empty() && agent.size() <= 64, field, ": an agent name of 1 to 64 characters, got ",
                   agent.size());
  MAGIST3R_REQUIRE(agent[0] != '.', field, ": an agent name must not start with '.', got '", agent, "'");
  for (char c : agent)
    MAGIST3R_REQUIRE(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.', field,
                     ": agent names use letters, digits, '_', '-' and '.', got '", agent, "'");
}

void EncodeSubmapMessage(const SubmapMessage& m, v1::SubmitRequest* out, const EncodeOptions& options) {
  out->set_agent(m.agent);
  EncodeSubmap(m.submap, out->mutable_submap(), options);
  EncodeSim(m.agent_from_submap, out->mutable_agent_from_submap());
  if (m.has_edge_to_previous) {
    v1::Edge* e = out->mutable_edge_to_previous();
    e->set_target(m.edge_to_previous.target);
    e->set_source(m.edge_to_previous.source);
    EncodeSim(m.edge_to_previous.target_from_source, e->mutable_target_from_source());
    for (int r = 0; r < 7; ++r)
      for (int c = 0; c < 7; ++c) e->add_information(m.edge_to_previous.information(r, c));
  }
  v1::Descriptor* d = out->mutable_retrieval_descriptor();
  d->set_dimension(m.descriptor.dimension);
  d->mutable_indices()->Add(m.descriptor.indices.begin(), m.descriptor.indices.end());
  d->mutable_values()->Add(m.descriptor.values.begin(), m.descriptor.values.end());
  if (m.features) EncodeFeatures(*m.features, out->mutable_features());
}

SubmapMessage DecodeSubmapMessage(const v1::SubmitRequest& in, const DecodeLimits& limits) {
  SubmapMessage m;
  CheckAgentName(in.agent(), "agent");
  m.agent = in.agent();
  MAGIST3R_REQUIRE(in.has_submap(), "submap: missing");
  m.submap = DecodeSubmap(in.submap(), in.agent(), limits);
  m.agent_from_submap = DecodeSim(in.agent_from_submap(), "agent_from_submap");
  m.has_edge_to_previous = in.has_edge_to_previous();
  if (m.has_edge_to_previous) {
    const v1::Edge& e = in.edge_to_previous();
    MAGIST3R_REQUIRE(e.source() == m.submap.id && e.target() >= 0 && e.target() < m.submap.id,
                     "edge_to_previous: must join an earlier submap (target) to this one (source ", m.submap.id,
                     "), got target ", e.target(), ", source ", e.source());
    m.edge_to_previous.target = e.target();
    m.edge_to_previous.source = e.source();
    m.edge_to_previous.target_from_source = DecodeSim(e.target_from_source(), "edge_to_previous.target_from_source");
    MAGIST3R_REQUIRE(e.information_size() == 49, "edge_to_previous.information: 7x7 = 49 values, got ",
                     e.information_size());
    for (int i = 0; i < 49; ++i) {
      CheckFinite(e.information(i), StrCat("edge_to_previous.information[", i, "]"));
      m.edge_to_previous.information(i / 7, i % 7) = e.information(i);
    }
  }
  const v1::Descriptor& d = in.retrieval_descriptor();
  MAGIST3R_REQUIRE(d.dimension() >= 0 && d.dimension() <= 100000000, "retrieval_descriptor.dimension: must be in [0, 1e8], got ",
                   d.dimension());
  m.descriptor.dimension = d.dimension();
  if (d.indices_size() > 0) {
    MAGIST3R_REQUIRE(d.indices_size() == d.values_size(), "retrieval_descriptor: one value per index, got ", d.indices_size(),
                     " indices and ", d.values_size(), " values");
    for (int i = 0; i < d.indices_size(); ++i) {
      MAGIST3R_REQUIRE(d.indices(i) < static_cast<std::uint32_t>(d.dimension()), "retrieval_descriptor.indices[", i, "]: ",
                       d.indices(i), " is not below the dimension ", d.dimension());
      MAGIST3R_REQUIRE(i == 0 || d.indices(i) > d.indices(i - 1), "retrieval_descriptor.indices: must be sorted and unique (",
                       d.indices(i), " at ", i, ")");
    }
  } else {
    MAGIST3R_REQUIRE(d.values_size() == 0 || d.values_size() == d.dimension(), "retrieval_descriptor.values: a dense descriptor has ",
                     d.dimension(), " values, got ", d.values_size());
  }
  CheckFiniteValues(d.values(), "retrieval_descriptor.values");
  m.descriptor.indices.assign(d.indices().begin(), d.indices().end());
  m.descriptor.values.assign(d.values().begin(), d.values().end());
  if (in.has_features()) m.features = std::make_shared<const KeyframeFeatures>(DecodeFeatures(in.features(), limits));
  return m;
}

void EncodePoses(const PublishedPoses& p, v1::PoseUpdate* out) {
  out->set_version(p.version);
  out->set_clock(p.clock);
  for (const Sim3d& s : p.world_from_submap) EncodeSim(s, out->add_world_from_submap());
  for (bool b : p.in_world) out->add_in_world(b);
}

PublishedPoses DecodePoses(const v1::PoseUpdate& u) {
  PublishedPoses p;
  p.version = u.version();
  p.clock = u.clock();
  MAGIST3R_REQUIRE(u.in_world_size() == u.world_from_submap_size(), "pose update: ", u.world_from_submap_size(),
                   " poses but ", u.in_world_size(), " in_world flags");
  for (int i = 0; i < u.world_from_submap_size(); ++i)
    p.world_from_submap.push_back(DecodeSim(u.world_from_submap(i), StrCat("world_from_submap[", i, "]")));
  p.in_world.assign(u.in_world().begin(), u.in_world().end());
  return p;
}

void EncodeLoopRecord(const LoopRecord& l, v1::LoopRecord* out) {
  out->set_query_agent(l.query_agent);
  out->set_query_submap(l.query_submap);
  out->set_candidate_agent(l.candidate_agent);
  out->set_candidate_submap(l.candidate_submap);
  out->set_score(l.score);
  out->set_inliers(l.inliers);
  out->set_accepted(l.accepted);
  out->set_linked_components(l.linked_components);
  out->set_pending(l.pending);
  out->set_rejected(l.rejected);
  out->set_in_graph(l.in_graph);
  EncodeSim(l.query_from_candidate, out->mutable_query_from_candidate());
  out->set_failure(l.failure);
  out->set_free_space_violation(l.free_space_violation);
}

LoopRecord DecodeLoopRecord(const v1::LoopRecord& in) {
  LoopRecord l;
  l.query_agent = in.query_agent();
  l.query_submap = in.query_submap();
  l.candidate_agent = in.candidate_agent();
  l.candidate_submap = in.candidate_submap();
  l.score = in.score();
  l.inliers = in.inliers();
  l.verified = true;
  l.accepted = in.accepted();
  l.linked_components = in.linked_components();
  l.pending = in.pending();
  l.rejected = in.rejected();
  l.in_graph = in.in_graph();
  l.query_from_candidate = DecodeSim(in.query_from_candidate(), "query_from_candidate");
  l.failure = in.failure();
  l.free_space_violation = in.free_space_violation();
  return l;
}

void EncodeSequence(const AgentSequence& seq, v1::SequenceInfo* out) {
  out->set_num_frames(seq.NumFrames());
  EncodeCamera(seq.Camera(), out->mutable_camera());
  out->set_has_depth(seq.HasDepth());
  out->set_has_ground_truth(seq.HasGroundTruth());
  for (int i = 0; i < seq.NumFrames(); ++i) out->add_timestamps(seq.Timestamp(i));
}

SequenceDescription DecodeSequence(const v1::SequenceInfo& in, const DecodeLimits& limits) {
  SequenceDescription d;
  MAGIST3R_REQUIRE(in.num_frames() >= 1 && in.num_frames() <= 10000000, "sequence.num_frames: must be in [1, 1e7], got ",
                   in.num_frames());
  MAGIST3R_REQUIRE(in.timestamps_size() == in.num_frames(), "sequence.timestamps: ", in.num_frames(),
                   " frames need as many timestamps, got ", in.timestamps_size());
  d.num_frames = in.num_frames();
  d.camera = DecodeCamera(in.camera(), "sequence.camera", limits);
  d.has_depth = in.has_depth();
  d.has_ground_truth = in.has_ground_truth();
  for (int i = 0; i < in.timestamps_size(); ++i) {
    CheckFinite(in.timestamps(i), StrCat("sequence.timestamps[", i, "]"));
    d.timestamps.push_back(in.timestamps(i));
  }
  return d;
}

void ReadFrameReply(const AgentSequence& seq, const v1::FrameRequest& req, v1::FrameReply* out) {
  out->set_id(req.id());
  try {
    MAGIST3R_REQUIRE(req.frame() >= 0 && req.frame() < seq.NumFrames(), "frame ", req.frame(), " is not in [0, ",
                     seq.NumFrames(), ")");
    EncodeImage(seq.ReadRgb(req.frame()), out->mutable_rgb());
    if (req.depth()) EncodeImage(seq.ReadDepth(req.frame()), out->mutable_depth());
    if (const std::optional<Rigid3d> pose = seq.GroundTruthWorldFromCam(req.frame())) {
      out->set_has_pose(true);
      EncodeRigid(pose->rotation, pose->translation, out->mutable_world_from_cam());
    }
  } catch (const Error& e) {
    out->Clear();
    out->set_id(req.id());
    out->set_error(e.what());
  }
}

RemoteFrame DecodeFrameReply(const v1::FrameReply& in, const SequenceDescription& seq, bool depth,
                             const DecodeLimits& limits) {
  RemoteFrame f;
  f.rgb = DecodeImage<std::uint8_t>(in.rgb(), "frame.rgb", limits);
  MAGIST3R_REQUIRE(f.rgb.width == seq.camera.width && f.rgb.height == seq.camera.height && f.rgb.channels == 3,
                   "frame.rgb: expected ", seq.camera.width, "x", seq.camera.height, "x3 (the sequence's camera), got ",
                   f.rgb.width, "x", f.rgb.height, "x", f.rgb.channels);
  if (depth) {
    f.depth = DecodeImage<float>(in.depth(), "frame.depth", limits);
    MAGIST3R_REQUIRE(f.depth.width == f.rgb.width && f.depth.height == f.rgb.height && f.depth.channels == 1,
                     "frame.depth: expected ", f.rgb.width, "x", f.rgb.height, "x1, got ", f.depth.width, "x",
                     f.depth.height, "x", f.depth.channels);
    for (float v : f.depth.data)
      MAGIST3R_REQUIRE(!std::isinf(v) && !(v < 0), "frame.depth: values must be >= 0 or NaN, got ", v);
  }
  if (in.has_pose()) f.world_from_cam = DecodeRigid(in.world_from_cam(), "frame.world_from_cam");
  return f;
}

void EncodeAgentStats(const AgentRunStats& s, v1::AgentStats* out) {
  out->set_frames_total(s.frames_total);
  out->set_frames_used(s.frames_used);
  out->set_frames_skipped(s.frames_skipped);
  out->set_windows(s.windows);
  out->set_submaps(s.submaps);
  out->set_failed_merges(s.failed_merges);
  out->set_segments(s.segments);
  out->set_seconds(s.seconds);
}

AgentRunStats DecodeAgentStats(const v1::AgentStats& in) {
  AgentRunStats s;
  s.frames_total = in.frames_total();
  s.frames_used = in.frames_used();
  s.frames_skipped = in.frames_skipped();
  s.windows = in.windows();
  s.submaps = in.submaps();
  s.failed_merges = in.failed_merges();
  s.segments = in.segments();
  s.seconds = in.seconds();
  return s;
}

void EncodeOrbOptions(const OrbOptions& o, v1::OrbOptions* out) {
  out->set_max_features(o.max_features);
  out->set_scale_factor(o.scale_factor);
  out->set_num_levels(o.num_levels);
  out->set_fast_threshold(o.fast_threshold);
  out->set_edge_threshold(o.edge_threshold);
  out->set_coarse_depth_width(o.coarse_depth_width);
  out->set_views(o.views);
}

OrbOptions DecodeOrbOptions(const v1::OrbOptions& in) {
  OrbOptions o;
  o.max_features = in.max_features();
  o.scale_factor = in.scale_factor();
  o.num_levels = in.num_levels();
  o.fast_threshold = in.fast_threshold();
  o.edge_threshold = in.edge_threshold();
  o.coarse_depth_width = in.coarse_depth_width();
  o.views = in.views() == 0 ? 1 : in.views();
  return o;
}

}  // namespace magist3r::net
