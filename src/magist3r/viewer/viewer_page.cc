#include "magist3r/viewer/viewer_page.h"

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// The viewer itself: a function of (container, scene JSON, points ArrayBuffer).
const char* kViewerJs = R"JS(
// magist3rView(root, scene, buffer) draws a run into `root` and returns
// {update(scene, buffer)}: a live page calls update with each new map; the
// camera, the toggles and the time slider stay as the user left them.
function magist3rView(root, scene, buffer) {
  const W = root.clientWidth || 900, H = root.clientHeight || 600;
  const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(1);
  renderer.setSize(W, H);
  renderer.setClearColor(0x101418);
  root.querySelector('.m3-canvas').appendChild(renderer.domElement);
  const view = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(60, W / H, 0.01, 1000);
  camera.up.set(0, -1, 0);  // the world's y points down (camera convention)
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  const panel = root.querySelector('.m3-panel');
  const title = panel.innerHTML;
  const hidden = {};  // what the user switched off, by key
  let pointSize = 2, timeValue = 1000, framed = false, content = null, updates = 0;
  function draw() { renderer.render(view, camera); }
  controls.addEventListener('change', draw);

  function build(scene, buffer) {
    if (content) {
      view.remove(content);
      content.traverse(o => { if (o.geometry) o.geometry.dispose(); if (o.material) o.material.dispose(); });
    }
    content = new THREE.Group();
    view.add(content);
    const state = {ready: false, live: !!scene.live, version: scene.version || 0, submaps: scene.submaps || 0,
                   updates: ++updates, points: 0, agents: [], trajectories: 0,
                   loops: {accepted: 0, refused: 0}, components_apart: 0};
    const n = scene.points;
    const box = new THREE.Box3();
    let cloud = null;
    if (n > 0) {
      const pos = new Float32Array(buffer, 0, 3 * n);
      const col = new Uint8Array(buffer, 12 * n, 3 * n);
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
      g.setAttribute('color', new THREE.BufferAttribute(col, 3, true));
      // Frame the bulk of the map, not its outliers: 2nd to 98th percentile per axis.
      const step = Math.max(1, Math.floor(n / 20000)), lo = [], hi = [];
      for (let ax = 0; ax < 3; ++ax) {
        const v = [];
        for (let i = 0; i < n; i += step) v.push(pos[3 * i + ax]);
        v.sort((x, y) => x - y);
        lo.push(v[Math.floor(0.02 * (v.length - 1))]);
        hi.push(v[Math.floor(0.98 * (v.length - 1))]);
      }
      box.set(new THREE.Vector3(...lo), new THREE.Vector3(...hi));
      cloud = new THREE.Points(g, new THREE.PointsMaterial({size: pointSize, sizeAttenuation: false,
                                                            vertexColors: THREE.VertexColors}));
      cloud.visible = !hidden.points;
      content.add(cloud);
      state.points = n;
    }
    const groups = {};
    let tmax = -Infinity, tmin = Infinity;
    const trajLines = [];
    scene.agents.forEach(a => {
      groups[a.name] = new THREE.Group();
      groups[a.name].visible = !hidden['agent:' + a.name];
      content.add(groups[a.name]);
      state.agents.push({name: a.name, in_world: a.in_world});
    });
    scene.trajectories.forEach(t => {
      const a = scene.agents[t.agent_index];
      const color = new THREE.Color(a.color[0] / 255, a.color[1] / 255, a.color[2] / 255);
      const pts = t.poses.map(p => new THREE.Vector3(p[1], p[2], p[3]));
      if (n === 0) pts.forEach(p => box.expandByPoint(p));
      t.poses.forEach(p => { tmax = Math.max(tmax, p[0]); tmin = Math.min(tmin, p[0]); });
      const g = new THREE.BufferGeometry().setFromPoints(pts);
      const line = new THREE.Line(g, new THREE.LineBasicMaterial({color: color, transparent: t.component !== 0,
                                                                 opacity: t.component !== 0 ? 0.45 : 1}));
      groups[t.agent].add(line);
      trajLines.push({line: line, times: t.poses.map(p => p[0])});
      if (t.component !== 0) state.components_apart++;
      // Camera frusta at about 25 poses: apex and the corners of the image plane.
      const fr = [];
      const s = 0.08, step = Math.max(1, Math.floor(t.poses.length / 25));
      const corners = [[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]];
      for (let k = 0; k < t.poses.length; k += step) {
        const p = t.poses[k];
        const q = new THREE.Quaternion(p[4], p[5], p[6], p[7]);
        const c = new THREE.Vector3(p[1], p[2], p[3]);
        const w = corners.map(v => new THREE.Vector3(v[0] * s, v[1] * s, v[2] * s).applyQuaternion(q).add(c));
        for (let j = 0; j < 4; ++j) { fr.push(c, w[j], w[j], w[(j + 1) % 4]); }
      }
      groups[t.agent].add(new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(fr),
                                                 new THREE.LineBasicMaterial({color: color})));
      state.trajectories++;
    });
    const loopGroups = {accepted: new THREE.Group(), refused: new THREE.Group()};
    loopGroups.accepted.visible = !hidden.accepted;
    loopGroups.refused.visible = !hidden.refused;
    content.add(loopGroups.accepted);
    content.add(loopGroups.refused);
    scene.loops.forEach(l => {
      if (!l.same_component) return;
      const g = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(...l.a), new THREE.Vector3(...l.b)]);
      if (l.accepted) {
        loopGroups.accepted.add(new THREE.Line(g, new THREE.LineBasicMaterial({color: 0x33ff66})));
        state.loops.accepted++;
      } else {
        const line = new THREE.Line(g, new THREE.LineDashedMaterial({color: 0xff4444, dashSize: 0.05, gapSize: 0.05}));
        line.computeLineDistances();
        loopGroups.refused.add(line);
        state.loops.refused++;
      }
    });
    // Frame the map once, when there is something to frame.
    if (!framed && !box.isEmpty()) {
      const centre = box.getCenter(new THREE.Vector3()), size = Math.max(1e-3, box.getSize(new THREE.Vector3()).length());
      controls.target.copy(centre);
      camera.position.copy(centre).add(new THREE.Vector3(0, -0.75 * size, -0.3 * size));
      camera.near = size / 1000;
      camera.far = size * 20;
      camera.updateProjectionMatrix();
      controls.update();
      framed = true;
    }
    // The panel: per-agent toggles, point size, loops, the timeline.
    panel.innerHTML = title;
    const add = html => { const d = document.createElement('div'); d.innerHTML = html; panel.appendChild(d); return d; };
    const toggle = (key, label, apply) => {
      const d = add('<label><input type="checkbox"' + (hidden[key] ? '' : ' checked') + '> ' + label + '</label>');
      d.querySelector('input').onchange = e => { hidden[key] = !e.target.checked; apply(e.target.checked); draw(); };
    };
    if (scene.live) add('<i>live: version ' + state.version + ', ' + state.submaps + ' submaps</i>');
    scene.agents.forEach(a => toggle('agent:' + a.name, '<span style="color:rgb(' + a.color.join(',') + ')">&#9632;</span> ' +
                                     a.name + (a.in_world ? '' : ' <i>(not linked)</i>'),
                                     on => { groups[a.name].visible = on; }));
    if (cloud) {
      toggle('points', 'points (' + n + (scene.total_points > n ? ' of ' + scene.total_points : '') + ')',
             on => { cloud.visible = on; });
      add('<label>point size <input type="range" min="1" max="8" value="' + pointSize + '"></label>')
          .querySelector('input').oninput = e => { pointSize = +e.target.value; cloud.material.size = pointSize; draw(); };
    }
    toggle('accepted', 'accepted loops (' + state.loops.accepted + ')', on => { loopGroups.accepted.visible = on; });
    toggle('refused', 'refused loops (' + state.loops.refused + ', dashed)', on => { loopGroups.refused.visible = on; });
    const applyTime = () => {
      const t = tmin + (tmax - tmin) * timeValue / 1000;
      trajLines.forEach(l => {
        let k = 0;
        while (k < l.times.length && l.times[k] <= t) ++k;
        l.line.geometry.setDrawRange(0, k);
      });
    };
    if (isFinite(tmax) && tmax > tmin) {
      add('<label>time <input type="range" min="0" max="1000" value="' + timeValue + '" class="m3-time"></label>')
          .querySelector('input').oninput = e => { timeValue = +e.target.value; applyTime(); draw(); };
      if (timeValue < 1000) applyTime();
    }
    draw();
    state.ready = true;
    const prev = window.magist3rState;
    state.first_submaps = prev && prev.first_submaps !== undefined ? prev.first_submaps : state.submaps;
    window.magist3rState = state;
    const pre = root.querySelector('.m3-state');
    if (pre) pre.textContent = JSON.stringify(state);
  }
  build(scene, buffer);
  return {update: build};
}

// A live page: asks the server for the map (scene.json?after=VERSION, which
// the server answers when the map is not that version any more, or after 3 s)
// `period` ms after each answer, and redraws when the version changed.
function magist3rLive(root, period) {
  let viewer = null, version = -1;
  function poll() {
    fetch('scene.json?after=' + version).then(r => r.json()).then(s => {
      if (s.version === version) return null;
      return fetch('points.bin').then(r => r.arrayBuffer()).then(b => {
        if (b.byteLength !== 15 * s.points) return;  // the map moved on in between: ask again
        version = s.version;
        if (viewer) viewer.update(s, b); else viewer = magist3rView(root, s, b);
      });
    }).catch(e => {}).then(() => setTimeout(poll, period));
  }
  poll();
}
)JS";

const char* kViewerCss =
    ".m3-view{position:relative;width:100%;background:#101418;font-family:sans-serif}"
    ".m3-panel{position:absolute;top:8px;left:8px;background:rgba(255,255,255,0.85);padding:6px 10px;"
    "font-size:13px;border-radius:4px;max-height:90%;overflow:auto}"
    ".m3-state{display:none}";

std::string ReadText(const std::filesystem::path& p) {
  const std::vector<std::uint8_t> bytes = ReadFileBytes(p.string());
  return std::string(bytes.begin(), bytes.end());
}

std::string Base64(const std::string& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(in[i]) << 16) | (static_cast<unsigned char>(in[i + 1]) << 8) |
                       static_cast<unsigned char>(in[i + 2]);
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += t[(v >> 6) & 63];
    out += t[v & 63];
  }
  if (i < in.size()) {
    unsigned v = static_cast<unsigned char>(in[i]) << 16;
    if (i + 1 < in.size()) v |= static_cast<unsigned char>(in[i + 1]) << 8;
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// JSON inside a <script>: "</" must not end the script.
std::string ScriptSafe(std::string s) {
  std::size_t pos = 0;
  while ((pos = s.find("</", pos)) != std::string::npos) {
    s.replace(pos, 2, "<\\/");
    pos += 3;
  }
  return s;
}

const char* kBody =
    "<div class=\"m3-view\" id=\"magist3r-view\" style=\"height:%HEIGHT%px\"><div class=\"m3-canvas\"></div>"
    "<div class=\"m3-panel\"><b>magist3r</b></div><pre class=\"m3-state\" id=\"magist3r-state\"></pre></div>\n";

std::string Body(int height) {
  std::string b = kBody;
  b.replace(b.find("%HEIGHT%"), 8, std::to_string(height));
  return b;
}

}  // namespace

std::string ThreeJsDir() {
  const char* env = std::getenv("MAGIST3R_THREE_JS_DIR");
  return env && *env ? env : "/usr/share/javascript/three";
}

std::string ThreeJsSources() {
  const std::filesystem::path dir = ThreeJsDir();
  const auto three = dir / "three.min.js", orbit = dir / "examples/js/controls/OrbitControls.js";
  std::error_code ec;
  MAGIST3R_REQUIRE(std::filesystem::is_regular_file(three, ec) && std::filesystem::is_regular_file(orbit, ec),
                   "the 3D view needs three.js: ", three.string(), " and ", orbit.string(),
                   " (Debian's libjs-three, installed by scripts/setup.sh; or set MAGIST3R_THREE_JS_DIR)");
  return ReadText(three) + "\n" + ReadText(orbit) + "\n";
}

std::string ServedViewerHtml(const std::string& title, bool live) {
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" << title << "</title><style>"
    << "body{margin:0}" << kViewerCss << "</style></head><body>\n"
    << "<div class=\"m3-view\" id=\"magist3r-view\" style=\"height:100vh\"><div class=\"m3-canvas\"></div>"
       "<div class=\"m3-panel\"><b>" << title << "</b></div><pre class=\"m3-state\" id=\"magist3r-state\"></pre></div>\n"
    << "<script src=\"three.js\"></script>\n<script>" << kViewerJs << "\n"
    << (live ? "magist3rLive(document.getElementById('magist3r-view'), 500);\n"
             : "Promise.all([fetch('scene.json').then(r => r.json()), fetch('points.bin').then(r => r.arrayBuffer())])"
               ".then(([s, b]) => magist3rView(document.getElementById('magist3r-view'), s, b))"
               ".catch(e => { document.getElementById('magist3r-state').textContent = JSON.stringify({ready: false, "
               "error: String(e)}); });\n")
    << "</script>\n</body></html>\n";
  return o.str();
}

std::string EmbeddedViewerSection(const ViewerScene& scene, const std::string& three_js, int height_px) {
  std::ostringstream o;
  o << "<style>" << kViewerCss << "</style>\n" << Body(height_px) << "<script>" << ScriptSafe(three_js)
    << "</script>\n<script>" << kViewerJs << "\n(function(){const scene = "
    << ScriptSafe(ViewerSceneJson(scene).dump()) << ";\nconst b64 = \"" << Base64(ViewerPointsBinary(scene))
    << "\";\nconst bin = atob(b64), buf = new ArrayBuffer(bin.length), u8 = new Uint8Array(buf);\n"
       "for (let i = 0; i < bin.length; ++i) u8[i] = bin.charCodeAt(i);\n"
       "magist3rView(document.getElementById('magist3r-view'), scene, buf);})();\n</script>\n";
  return o.str();
}

std::string EmbeddedViewerHtml(const ViewerScene& scene, const std::string& three_js, const std::string& title) {
  return "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + title +
         "</title><style>body{margin:0}</style></head><body>\n" + EmbeddedViewerSection(scene, three_js, 700) +
         "</body></html>\n";
}

}  // namespace magist3r
