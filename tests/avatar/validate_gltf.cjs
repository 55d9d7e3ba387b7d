// Khronos glTF Validator on one .glb: prints {numErrors, numWarnings, hasSkins, animationCount, messages}; exit 1 on errors.
// Run: NODE_PATH=.venv/node/node_modules node tests/avatar/validate_gltf.cjs file.glb
const fs = require("fs");
const validator = require("gltf-validator");

const bytes = new Uint8Array(fs.readFileSync(process.argv[2]));
validator.validateBytes(bytes, { maxIssues: 50 }).then((report) => {
  const out = {
    numErrors: report.issues.numErrors,
    numWarnings: report.issues.numWarnings,
    hasSkins: report.info.hasSkins,
    animationCount: report.info.animationCount,
    messages: report.issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ""}: ${m.message}`),
  };
  console.log(JSON.stringify(out));
  process.exit(out.numErrors > 0 ? 1 : 0);
}, (err) => { console.error(String(err)); process.exit(2); });
