#include "magist3r/io/colmap_writer.h"

#include <filesystem>
#include <fstream>
#include <map>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

std::ofstream OpenForWriting(const std::string& path) {
  std::ofstream out(path, std::ios::trunc);
  MAGIST3R_REQUIRE(out.good(), "cannot open ", path, " for writing");
  return out;
}

void Finish(std::ofstream& out, const std::string& path) {
  out.close();
  MAGIST3R_REQUIRE(!out.fail(), "failed writing ", path);
}

// Non-comment lines with their numbers; blank lines kept (images.txt needs them).
std::vector<TextLine> ReadLinesKeepBlank(const std::string& path) {
  RequireFile(path, "COLMAP model file");
  std::ifstream in(path);
  MAGIST3R_REQUIRE(in.good(), "cannot open file ", path);
  std::vector<TextLine> lines;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::string t = Trim(line);
    if (!t.empty() && t[0] == '#') continue;
    lines.push_back({number, std::move(t)});
  }
  return lines;
}

}  // namespace

void WriteColmapTextModel(const std::string& folder, const ColmapModel& model) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  MAGIST3R_REQUIRE(!ec, "cannot create folder ", folder, ": ", ec.message());
  const fs::path dir(folder);

  const std::string cameras_path = (dir / "cameras.txt").string();
  std::ofstream cams = OpenForWriting(cameras_path);
  cams << "# Camera list with one line of data per camera:\n"
       << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
       << "# Number of cameras: " << model.cameras.size() << "\n";
  for (std::size_t i = 0; i < model.cameras.size(); ++i) {
    const PinholeCamera& c = model.cameras[i];
    c.Check(StrCat("COLMAP camera ", i + 1));
    cams << i + 1 << " PINHOLE " << c.width << ' ' << c.height << ' ' << FormatDouble(c.fx) << ' '
         << FormatDouble(c.fy) << ' ' << FormatDouble(c.cx + 0.5) << ' '
         << FormatDouble(c.cy + 0.5) << '\n';
  }
  Finish(cams, cameras_path);

  const std::string images_path = (dir / "images.txt").string();
  std::ofstream imgs = OpenForWriting(images_path);
  imgs << "# Image list with two lines of data per image:\n"
       << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
       << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
       << "# Number of images: " << model.images.size()
       << ", mean observations per image: 0\n";
  for (std::size_t i = 0; i < model.images.size(); ++i) {
    const ColmapImage& im = model.images[i];
    MAGIST3R_REQUIRE(im.camera_index >= 0 &&
                         im.camera_index < static_cast<int>(model.cameras.size()),
                     "COLMAP image '", im.name, "': camera_index ", im.camera_index,
                     " is not one of the ", model.cameras.size(), " cameras");
    MAGIST3R_REQUIRE(!im.name.empty() && Trim(im.name) == im.name &&
                         im.name.find('\n') == std::string::npos,
                     "COLMAP image name '", im.name,
                     "' must be non-empty, without line breaks or surrounding spaces");
    const Rigid3d cam_from_world = im.world_from_cam.Inverse();
    const Eigen::Quaterniond& q = cam_from_world.rotation;
    const Eigen::Vector3d& t = cam_from_world.translation;
    imgs << i + 1 << ' ' << FormatDouble(q.w()) << ' ' << FormatDouble(q.x()) << ' '
         << FormatDouble(q.y()) << ' ' << FormatDouble(q.z()) << ' ' << FormatDouble(t.x()) << ' '
         << FormatDouble(t.y()) << ' ' << FormatDouble(t.z()) << ' ' << im.camera_index + 1 << ' '
         << im.name << "\n\n";
  }
  Finish(imgs, images_path);

  const PointCloud& pc = model.points;
  MAGIST3R_CHECK(!pc.HasColors() || pc.colors.size() == pc.size());
  const std::string points_path = (dir / "points3D.txt").string();
  std::ofstream pts = OpenForWriting(points_path);
  pts << "# 3D point list with one line of data per point:\n"
      << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      << "# Number of points: " << pc.size() << ", mean track length: 0\n";
  std::string line;
  for (std::size_t i = 0; i < pc.size(); ++i) {
    const Eigen::Vector3f& p = pc.points[i];
    const Color3u8 c = pc.HasColors() ? pc.colors[i] : Color3u8(128, 128, 128);
    line = StrCat(i + 1, ' ', FormatFloat(p.x()), ' ', FormatFloat(p.y()), ' ',
                  FormatFloat(p.z()), ' ', int(c[0]), ' ', int(c[1]), ' ', int(c[2]), " 0\n");
    pts << line;
  }
  Finish(pts, points_path);
}

ColmapModel ReadColmapTextModel(const std::string& folder) {
  RequireDirectory(folder, "COLMAP model folder");
  const fs::path dir(folder);
  ColmapModel model;

  std::map<long long, int> camera_index_of_id;
  const std::string cameras_path = (dir / "cameras.txt").string();
  for (const TextLine& l : ReadLinesKeepBlank(cameras_path)) {
    if (l.text.empty()) continue;
    const std::string where = StrCat(cameras_path, ":", l.number);
    const std::vector<std::string> f = SplitWhitespace(l.text);
    MAGIST3R_REQUIRE(f.size() >= 4, where, ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    const long long id = ParseInt(f[0], where);
    const std::string& name = f[1];
    const int w = static_cast<int>(ParseInt(f[2], where));
    const int h = static_cast<int>(ParseInt(f[3], where));
    PinholeCamera c;
    if (name == "PINHOLE") {
      MAGIST3R_REQUIRE(f.size() == 8, where, ": PINHOLE needs 4 parameters (fx fy cx cy)");
      c = PinholeCamera(ParseDouble(f[4], where), ParseDouble(f[5], where),
                        ParseDouble(f[6], where) - 0.5, ParseDouble(f[7], where) - 0.5, w, h);
    } else if (name == "SIMPLE_PINHOLE") {
      MAGIST3R_REQUIRE(f.size() == 7, where, ": SIMPLE_PINHOLE needs 3 parameters (f cx cy)");
      const double focal = ParseDouble(f[4], where);
      c = PinholeCamera(focal, focal, ParseDouble(f[5], where) - 0.5,
                        ParseDouble(f[6], where) - 0.5, w, h);
    } else {
      ThrowError(where, ": camera model ", name,
                 " is not supported (PINHOLE and SIMPLE_PINHOLE are)");
    }
    c.Check(where);
    MAGIST3R_REQUIRE(camera_index_of_id.emplace(id, static_cast<int>(model.cameras.size())).second,
                     where, ": duplicate camera id ", id);
    model.cameras.push_back(c);
  }

  const std::string images_path = (dir / "images.txt").string();
  const std::vector<TextLine> lines = ReadLinesKeepBlank(images_path);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].text.empty()) continue;
    const std::string where = StrCat(images_path, ":", lines[i].number);
    const std::vector<std::string> f = SplitWhitespace(lines[i].text);
    MAGIST3R_REQUIRE(f.size() >= 10, where,
                     ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got ", f.size(),
                     " fields");
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = ParseDouble(f[k + 1], where);
    const Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
    MAGIST3R_REQUIRE(q.norm() > 1e-6, where, ": quaternion has zero length");
    const long long cam_id = ParseInt(f[8], where);
    const auto it = camera_index_of_id.find(cam_id);
    MAGIST3R_REQUIRE(it != camera_index_of_id.end(), where, ": camera id ", cam_id,
                     " is not in ", cameras_path);
    ColmapImage im;
    im.camera_index = it->second;
    // The name is the rest of the line after the camera id (it may hold spaces).
    std::size_t p = 0;
    for (int k = 0; k < 9; ++k) {
      p = lines[i].text.find_first_not_of(" \t", p);
      p = lines[i].text.find_first_of(" \t", p);
    }
    im.name = Trim(lines[i].text.substr(p));
    im.world_from_cam = Rigid3d(q, Eigen::Vector3d(v[4], v[5], v[6])).Inverse();
    model.images.push_back(std::move(im));
    ++i;  // the POINTS2D line (possibly empty) belongs to this image
  }

  const std::string points_path = (dir / "points3D.txt").string();
  for (const TextLine& l : ReadDataLines(points_path)) {
    const std::string where = StrCat(points_path, ":", l.number);
    const std::vector<std::string> f = SplitWhitespace(l.text);
    MAGIST3R_REQUIRE(f.size() >= 8 && (f.size() - 8) % 2 == 0, where,
                     ": expected POINT3D_ID X Y Z R G B ERROR TRACK[], got ", f.size(), " fields");
    model.points.points.emplace_back(ParseDouble(f[1], where), ParseDouble(f[2], where),
                                     ParseDouble(f[3], where));
    Color3u8 c;
    for (int k = 0; k < 3; ++k) {
      const long long v = ParseInt(f[4 + k], where);
      MAGIST3R_REQUIRE(v >= 0 && v <= 255, where, ": colour value ", v, " is not in 0..255");
      c[k] = static_cast<std::uint8_t>(v);
    }
    model.points.colors.push_back(c);
  }
  return model;
}

}  // namespace magist3r
