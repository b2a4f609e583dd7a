// Validate glTF binaries with the Khronos glTF validator; prints one JSON report per file, exit 1 on any error.
// node js/validate_gltf.js FILE.glb ...
const fs = require("fs");
const validator = require("gltf-validator");

async function main(files) {
  let failed = false;
  for (const f of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(f)));
    const issues = report.issues;
    console.log(JSON.stringify({ file: f, errors: issues.numErrors, warnings: issues.numWarnings, messages: issues.messages }));
    failed = failed || issues.numErrors > 0;
  }
  process.exit(failed ? 1 : 0);
}
main(process.argv.slice(2)).catch((e) => { console.error(e); process.exit(2); });
