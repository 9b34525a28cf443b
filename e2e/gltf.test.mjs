// A `spacetime export` file loaded by three.js's GLTFLoader in Debian's
// Chromium (driven by playwright-core), its animation played: run by
// cli/tests/gltf.rs with the file and the expected joint positions.
//
//   node gltf.test.mjs MODEL.glb EXPECT.json
//
// EXPECT.json: {"frame_time": s, "frames": n, "checks": [{"frame": f,
// "joint": name, "position": [x, y, z]}], "screenshot"?: {"frame": f,
// "path": PNG}} in metres. Prints one JSON line: {"animations",
// "duration", "nodes", "skinned": [{"frame", "min", "max"}] (the skinned
// body's box as three.js skins it, when the file has one), "errors": [..]},
// and exits 1 when a check fails.
import { createServer } from 'node:http';
import { readFileSync } from 'node:fs';
import { chromium } from 'playwright-core';

const [model, expectPath] = process.argv.slice(2);
const expect = JSON.parse(readFileSync(expectPath, 'utf8'));
const browserPath = process.env.CHROMIUM || '/usr/bin/chromium';
const here = new URL('.', import.meta.url).pathname;

const page = `<!doctype html><html><head><script type="importmap">
{"imports": {"three": "/three/build/three.module.js", "three/addons/": "/three/examples/jsm/"}}
</script></head><body><script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const expect = ${JSON.stringify(expect)};
new GLTFLoader().load('/model.glb', (gltf) => {
  const errors = [];
  const scene = gltf.scene;
  const mixer = new THREE.AnimationMixer(scene);
  const clip = gltf.animations.find((a) => a.name === 'motion');
  if (!clip) errors.push('no animation named motion');
  else mixer.clipAction(clip).play();
  let nodes = 0;
  scene.traverse(() => { nodes += 1; });
  for (const c of expect.checks) {
    mixer.setTime(c.frame * expect.frame_time);
    scene.updateMatrixWorld(true);
    const o = scene.getObjectByName(c.joint);
    if (!o) { errors.push('no node ' + c.joint); continue; }
    const p = new THREE.Vector3();
    o.getWorldPosition(p);
    const d = Math.hypot(p.x - c.position[0], p.y - c.position[1], p.z - c.position[2]);
    if (!(d < 1e-4)) errors.push(c.joint + ' at frame ' + c.frame + ': ' + p.toArray() + ' vs ' + c.position);
  }
  // A skinned body (export --mesh): its box, skinned by three.js, at each
  // checked frame.
  const skinned = [];
  let body = null;
  scene.traverse((o) => { if (o.isSkinnedMesh) body = o; });
  if (body) {
    const frames = [...new Set(expect.checks.map((c) => c.frame))];
    for (const f of frames) {
      mixer.setTime(f * expect.frame_time);
      scene.updateMatrixWorld(true);
      body.computeBoundingBox();
      const b = body.boundingBox;
      skinned.push({ frame: f, min: b.min.toArray(), max: b.max.toArray() });
    }
  }
  if (expect.screenshot) {
    mixer.setTime(expect.screenshot.frame * expect.frame_time);
    scene.updateMatrixWorld(true);
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setSize(640, 480);
    document.body.appendChild(renderer.domElement);
    const view = new THREE.Scene();
    view.background = new THREE.Color(0xf4f4f4);
    view.add(scene);
    view.add(new THREE.HemisphereLight(0xffffff, 0x8899aa, 2.0));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 5, 4);
    view.add(sun);
    const box = new THREE.Box3().setFromObject(body || scene);
    const c = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length();
    const cam = new THREE.PerspectiveCamera(35, 640 / 480, 0.01, 100);
    cam.position.set(c.x + size * 1.2, c.y + size * 0.3, c.z + size * 1.2);
    cam.lookAt(c);
    renderer.render(view, cam);
  }
  window.result = { animations: gltf.animations.length, duration: clip ? clip.duration : -1, nodes, skinned, errors };
}, undefined, (e) => { window.result = { errors: ['load failed: ' + e] }; });
</script></body></html>`;

const server = createServer((req, res) => {
  const url = new URL(req.url, 'http://localhost');
  try {
    if (url.pathname === '/') {
      res.writeHead(200, { 'content-type': 'text/html' });
      res.end(page);
    } else if (url.pathname === '/model.glb') {
      res.writeHead(200, { 'content-type': 'model/gltf-binary' });
      res.end(readFileSync(model));
    } else if (url.pathname.startsWith('/three/')) {
      const file = here + 'node_modules' + url.pathname;
      res.writeHead(200, { 'content-type': 'text/javascript' });
      res.end(readFileSync(file));
    } else {
      res.writeHead(404);
      res.end();
    }
  } catch (e) {
    res.writeHead(500);
    res.end(String(e));
  }
});
await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
const port = server.address().port;

const browser = await chromium.launch({
  executablePath: browserPath,
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
let result;
try {
  const tab = await browser.newPage();
  const pageErrors = [];
  tab.on('pageerror', (e) => pageErrors.push(String(e)));
  await tab.goto(`http://127.0.0.1:${port}/`);
  await tab.waitForFunction(() => window.result !== undefined, null, { timeout: 30000 });
  result = await tab.evaluate(() => window.result);
  result.errors.push(...pageErrors);
  if (expect.screenshot) {
    await tab.locator('canvas').screenshot({ path: expect.screenshot.path });
  }
} finally {
  await browser.close();
  server.close();
}
console.log(JSON.stringify(result));
process.exit(result.errors.length === 0 ? 0 : 1);
