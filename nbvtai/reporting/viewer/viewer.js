// The episode viewer of `nbv show --html`: one or more replayed episodes of one scene, side by side in one
// canvas under one camera. nbvtai.reporting.viewer writes the data into #episode-data (metres, z up) and
// inlines this module with three.js; nothing is fetched.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const data = JSON.parse(document.getElementById('episode-data').textContent);
const drones = data.drones;
const viewColours = data.view_colours.map((hex) => new THREE.Color(hex));
const notCovered = new THREE.Color(data.not_covered_colour);
// Each frustum is 8 line segments (apex to the 4 corners, then the rim), 2 vertices each.
const FRUSTUM_VERTICES = 16;

const canvas = document.getElementById('scene');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(new THREE.Color(data.background_colour));
renderer.setScissorTest(true);

const meshGeometry = new THREE.BufferGeometry();
meshGeometry.setAttribute('position', new THREE.Float32BufferAttribute(data.mesh.vertices, 3));
meshGeometry.setIndex(data.mesh.triangles);
meshGeometry.computeVertexNormals();
const pointPositions = new THREE.Float32BufferAttribute(data.gt_points, 3);

const bounds = new THREE.Box3().setFromBufferAttribute(meshGeometry.getAttribute('position'));
bounds.union(new THREE.Box3().setFromBufferAttribute(pointPositions)); // a page without a mesh frames its points
for (const panel of data.panels) {
  bounds.union(new THREE.Box3().setFromArray(panel.positions));
}
const centre = bounds.getCenter(new THREE.Vector3());
const radius = Math.max(bounds.getSize(new THREE.Vector3()).length() / 2, 1e-3);

function frustumSegments(panel) {
  // panel.frusta: per view, per drone, 4 corners (top left, top right, bottom right, bottom left) of 3 numbers.
  const positions = [];
  const colours = [];
  for (let view = 0; view < panel.views; view++) {
    const colour = viewColours[view];
    for (let drone = 0; drone < drones; drone++) {
      const at = (view * drones + drone) * 3;
      const apex = panel.positions.slice(at, at + 3);
      const corner = (k) => panel.frusta.slice(((view * drones + drone) * 4 + k) * 3, ((view * drones + drone) * 4 + k) * 3 + 3);
      for (let k = 0; k < 4; k++) positions.push(...apex, ...corner(k));
      for (let k = 0; k < 4; k++) positions.push(...corner(k), ...corner((k + 1) % 4));
      for (let v = 0; v < FRUSTUM_VERTICES; v++) colours.push(colour.r, colour.g, colour.b);
    }
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(positions, 3));
  geometry.setAttribute('color', new THREE.Float32BufferAttribute(colours, 3));
  return geometry;
}

function pathOfDrone(panel, drone) {
  const positions = [];
  for (let view = 0; view < panel.views; view++) {
    const at = (view * drones + drone) * 3;
    positions.push(...panel.positions.slice(at, at + 3));
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.Float32BufferAttribute(positions, 3));
  const line = new THREE.Line(geometry, new THREE.LineDashedMaterial({ color: 0x404040, dashSize: radius / 40, gapSize: radius / 60 }));
  line.computeLineDistances();
  return line;
}

const overlays = document.getElementById('overlays');
const panels = data.panels.map((panel) => {
  const scene = new THREE.Scene();
  scene.add(new THREE.AmbientLight(0xffffff, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.4);
  sun.position.set(0.4, -0.6, 1.0);
  scene.add(sun);
  const surface = new THREE.Mesh(
    meshGeometry,
    new THREE.MeshLambertMaterial({ color: 0x9aa0a6, transparent: true, opacity: 0.35, depthWrite: false, side: THREE.DoubleSide }),
  );
  scene.add(surface);
  const pointGeometry = new THREE.BufferGeometry();
  pointGeometry.setAttribute('position', pointPositions);
  const pointColours = new THREE.Float32BufferAttribute(new Float32Array(pointPositions.count * 3), 3);
  pointGeometry.setAttribute('color', pointColours);
  scene.add(new THREE.Points(pointGeometry, new THREE.PointsMaterial({ size: 3, sizeAttenuation: false, vertexColors: true })));
  const frusta = frustumSegments(panel);
  scene.add(new THREE.LineSegments(frusta, new THREE.LineBasicMaterial({ vertexColors: true })));
  const paths = [];
  for (let drone = 0; drone < drones; drone++) {
    paths.push(pathOfDrone(panel, drone));
    scene.add(paths[drone]);
  }
  const overlay = document.createElement('div');
  overlay.className = 'panel';
  const title = document.createElement('div');
  title.className = 'policy';
  title.textContent = panel.policy;
  const about = document.createElement('div');
  about.className = 'about';
  about.textContent = `${data.scene}, seed ${panel.seed}: AUC ${(100 * panel.auc).toFixed(1)}%, final coverage ${(100 * panel.final_coverage).toFixed(1)}%`;
  const settings = document.createElement('div');
  settings.className = 'settings';
  settings.textContent = Object.entries(panel.settings)
    .map(([key, value]) => `${key}: ${typeof value === 'string' ? value : JSON.stringify(value)}`)
    .join('  ·  ');
  const coverage = document.createElement('div');
  coverage.className = 'coverage';
  overlay.append(title, about, settings, coverage);
  overlays.append(overlay);
  return { panel, scene, pointGeometry, pointColours, frusta, paths, coverage };
});

const camera = new THREE.PerspectiveCamera(40, 1, radius / 100, radius * 20);
camera.up.set(0, 0, 1);
camera.position.copy(centre).add(new THREE.Vector3(1.1, -1.6, 1.0).multiplyScalar(radius * 0.95));
const controls = new OrbitControls(camera, canvas);
controls.target.copy(centre);
controls.update();

function render() {
  const width = canvas.clientWidth;
  const height = canvas.clientHeight;
  const size = renderer.getSize(new THREE.Vector2());
  if (size.x !== width || size.y !== height) renderer.setSize(width, height, false);
  const share = width / panels.length;
  camera.aspect = share / height;
  camera.updateProjectionMatrix();
  panels.forEach((item, index) => {
    const left = Math.round(index * share);
    const right = Math.round((index + 1) * share);
    renderer.setViewport(left, 0, right - left, height);
    renderer.setScissor(left, 0, right - left, height);
    renderer.render(item.scene, camera);
  });
}

const slider = document.getElementById('view');
const viewText = document.getElementById('view-text');
slider.max = String(data.views);

function showView(requested) {
  const view = Math.min(Math.max(Math.round(requested) || data.views, 1), data.views);
  slider.value = String(view);
  viewText.textContent = `after view ${view} of ${data.views}`;
  for (const item of panels) {
    const shown = Math.min(view, item.panel.views); // an episode that ended early keeps its last view
    const colours = item.pointColours.array;
    item.panel.first_view.forEach((first, point) => {
      const colour = first >= 0 && first < shown ? viewColours[first] : notCovered;
      colours[3 * point] = colour.r;
      colours[3 * point + 1] = colour.g;
      colours[3 * point + 2] = colour.b;
    });
    item.pointColours.needsUpdate = true;
    // Points ordered by view with counts per view (an exported cloud): only those the views so far saw are drawn.
    if (item.panel.points_through_view) item.pointGeometry.setDrawRange(0, item.panel.points_through_view[shown - 1]);
    item.frusta.setDrawRange(0, shown * drones * FRUSTUM_VERTICES);
    for (const path of item.paths) path.geometry.setDrawRange(0, shown);
    const ratio = item.panel.coverage_curve[shown - 1];
    item.coverage.textContent = `after view ${shown}: coverage ratio ${(100 * ratio).toFixed(1)}%`;
  }
  document.body.dataset.view = String(view);
  render();
}

function viewOfHash() {
  const match = /view=(\d+)/.exec(window.location.hash);
  return match ? Number(match[1]) : data.views;
}

slider.addEventListener('input', () => {
  showView(Number(slider.value));
  history.replaceState(null, '', `#view=${slider.value}`);
});
window.addEventListener('hashchange', () => showView(viewOfHash()));
window.addEventListener('resize', render);
controls.addEventListener('change', render);
showView(viewOfHash());
document.body.dataset.ready = 'true';
