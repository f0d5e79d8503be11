// Load a GLB with three.js' GLTFLoader, render it through the file's own camera,
// and publish what was loaded as window.povballoon (read by the tests).
//   view.html?file=URL&w=W&h=H&t=SECONDS&bg=RRGGBB&lights=JSON
// lights: [[x, y, z, r, g, b, intensity], ...] in the file's (right-handed) frame.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const q = new URLSearchParams(location.search);
const width = Number(q.get("w") || 320), height = Number(q.get("h") || 240);
const time = q.has("t") ? Number(q.get("t")) : null;

function report(value) { window.povballoon = value; }

try {
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(width, height);
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  document.body.appendChild(renderer.domElement);

  const gltf = await new GLTFLoader().loadAsync(q.get("file"));
  const scene = new THREE.Scene();          // gltf.scene is a Group: no background of its own
  scene.add(gltf.scene);
  scene.background = new THREE.Color("#" + (q.get("bg") || "f2ede0"));
  scene.add(new THREE.AmbientLight(0xffffff, 0.35));
  for (const [x, y, z, r, g, b, k] of JSON.parse(q.get("lights") || "[[-5, 8, 8, 1, 1, 1, 2.5]]")) {
    const light = new THREE.DirectionalLight(new THREE.Color(r, g, b), k);
    light.position.set(x, y, z);
    scene.add(light);
  }
  let camera = gltf.cameras[0];
  if (!camera) {
    camera = new THREE.PerspectiveCamera(40, width / height, 0.01, 1000);
    camera.position.set(0, 1.5, 9);
  }
  camera.aspect = width / height;
  camera.updateProjectionMatrix();

  const meshes = [];
  scene.traverse((o) => { if (o.isMesh) meshes.push(o); });
  const clip = gltf.animations[0] || null;
  if (clip && time !== null) {
    const mixer = new THREE.AnimationMixer(gltf.scene);
    mixer.clipAction(clip).play();
    mixer.setTime(time);
  }
  renderer.render(scene, camera);
  const mesh = meshes[0];
  const geometry = mesh.geometry;
  report({
    ok: true,
    meshes: meshes.length,
    vertexCount: geometry.attributes.position.count,
    triangleCount: geometry.index ? geometry.index.count / 3 : geometry.attributes.position.count / 3,
    morphTargets: (geometry.morphAttributes.position || []).length,
    influences: Array.from(mesh.morphTargetInfluences || []),
    animations: gltf.animations.map((a) => ({
      name: a.name, duration: a.duration,
      tracks: a.tracks.map((t) => ({ name: t.name, times: t.times.length,
                                      interpolation: t.getInterpolation() === THREE.InterpolateDiscrete ? "STEP" : "other" })),
    })),
    material: { type: mesh.material.type, transmission: mesh.material.transmission ?? 0,
                hasMap: Boolean(mesh.material.map), roughness: mesh.material.roughness },
    cameras: gltf.cameras.length,
    webgl2: renderer.capabilities.isWebGL2 ?? true,
  });
} catch (err) {
  report({ ok: false, error: String(err && err.stack || err) });
}
