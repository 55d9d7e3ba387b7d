// The avatar page's viewer: the rigged GLB in an orbit view with its walk playing (or the
// canonical pose), and the VRM loaded through three-vrm to show its humanoid bones.
// Bundled by esbuild into one classic script (pfavatar.page.bundle): a page opened from file://
// may neither import ES modules nor fetch files, so the models come as base64 strings that
// models.js sets on window.PFAVATAR_MODELS. window.pfavatar reports the state to tests.
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { VRMLoaderPlugin } from "@pixiv/three-vrm";

const state = (window.pfavatar = { ready: false, animating: false, frames: 0, walkTime: 0, vrm: null, error: null });

function bytes(base64) {
  const text = atob(base64);
  const out = new Uint8Array(text.length);
  for (let i = 0; i < text.length; i++) out[i] = text.charCodeAt(i);
  return out.buffer;
}

function parse(loader, base64) {
  return new Promise((resolve, reject) => loader.parse(bytes(base64), "", resolve, reject));
}

function setText(id, text) {
  const el = document.getElementById(id);
  if (el) el.textContent = text;
}

async function showAvatar(models) {
  const canvas = document.getElementById("viewer");
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(canvas.dataset.background || "#dde3ea");
  const gltf = await parse(new GLTFLoader(), models.glb);
  scene.add(gltf.scene);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const centre = box.getCenter(new THREE.Vector3());
  const height = box.getSize(new THREE.Vector3()).y;
  const camera = new THREE.PerspectiveCamera(35, canvas.clientWidth / canvas.clientHeight, 0.05, 50);
  camera.position.set(centre.x, centre.y, centre.z + 1.9 * height);
  const controls = new OrbitControls(camera, canvas);
  controls.target.copy(centre);
  controls.update();
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const walk = gltf.animations.length ? mixer.clipAction(gltf.animations[0]) : null;
  const skinned = [];
  gltf.scene.traverse((o) => o.isSkinnedMesh && skinned.push(o));
  // the walk cycle moves forward; the viewer keeps it in place (the root keeps its rest x and z)
  const root = skinned.length ? skinned[0].skeleton.bones[0] : null;
  const rest = root ? root.position.clone() : null;
  const toggle = document.getElementById("pose-toggle");
  function play(on) {
    state.animating = Boolean(on && walk);
    if (state.animating) walk.play();
    else {
      if (walk) walk.stop();
      skinned.forEach((m) => m.skeleton.pose());
    }
    if (toggle) toggle.textContent = state.animating ? "show the canonical pose" : "play the walk";
  }
  if (toggle) toggle.addEventListener("click", () => play(!state.animating));
  play(true);
  const clock = new THREE.Clock();
  renderer.setAnimationLoop(() => {
    mixer.update(clock.getDelta());
    if (root) root.position.set(rest.x, root.position.y, rest.z);
    state.frames += 1;
    state.walkTime = walk ? walk.time : 0;
    controls.update();
    renderer.render(scene, camera);
  });
}

async function loadVRM(models) {
  const loader = new GLTFLoader();
  loader.register((parser) => new VRMLoaderPlugin(parser));
  const gltf = await parse(loader, models.vrm);
  const vrm = gltf.userData.vrm;
  if (!vrm || !vrm.humanoid) throw new Error("avatar.vrm: three-vrm found no VRM humanoid");
  const bones = Object.keys(vrm.humanoid.humanBones).filter((b) => vrm.humanoid.getRawBoneNode(b));
  state.vrm = { name: vrm.meta.name, specVersion: vrm.meta.metaVersion, bones };
  setText("vrm-status", `avatar.vrm (VRM 1.0) loaded by three-vrm: ${bones.length} humanoid bones`);
}

async function main() {
  const models = window.PFAVATAR_MODELS;
  if (!models) throw new Error("models.js did not set the models (is it beside index.html?)");
  await showAvatar(models);
  if (models.vrm) await loadVRM(models);
  state.ready = true;
}

main().catch((err) => {
  state.error = String(err && err.stack ? err.stack : err);
  setText("viewer-status", `the viewer failed: ${err}`);
  console.error(err);
});
