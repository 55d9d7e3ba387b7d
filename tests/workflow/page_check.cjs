// Opens an avatar page from file:// in headless Chromium (no file-access flags, as a user's
// browser is), waits for its viewer, and prints what the test asserts on as JSON: console
// errors, failed requests, every requested URL, the time to open, the viewer's state; writes
// two canvas screenshots 0.5 s apart and one of the whole page.
// usage: node page_check.cjs <index.html> <out folder>   (NODE_PATH: the folder holding playwright-core)
const fs = require("fs");
const path = require("path");
const { chromium } = require("playwright-core");

const [page_path, out] = process.argv.slice(2);
const FLAGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
  "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"];

(async () => {
  const browser = await chromium.launch({ executablePath: process.env.CHROMIUM || "/usr/bin/chromium", headless: true, args: FLAGS });
  const report = { console_errors: [], failed: [], requests: [] };
  try {
    const page = await (await browser.newContext({ viewport: { width: 1280, height: 900 } })).newPage();
    page.on("console", (m) => m.type() === "error" && report.console_errors.push(m.text()));
    page.on("pageerror", (e) => report.console_errors.push(String(e)));
    page.on("requestfailed", (r) => report.failed.push(`${r.url().slice(0, 200)}: ${r.failure() && r.failure().errorText}`));
    page.on("request", (r) => report.requests.push(r.url().slice(0, 200)));
    const start = Date.now();
    await page.goto("file://" + path.resolve(page_path));
    await page.waitForFunction(() => window.pfavatar && (window.pfavatar.ready || window.pfavatar.error), null, { timeout: 60000 });
    report.open_s = (Date.now() - start) / 1000;
    report.state = await page.evaluate(() => window.pfavatar);
    // the canvas twice, 0.5 s apart, read inside the page (a screenshot's own time would blur the interval)
    const shots = await page.evaluate(async () => {
      const canvas = document.getElementById("viewer");
      const first = { png: canvas.toDataURL("image/png"), walkTime: window.pfavatar.walkTime };
      await new Promise((resolve) => setTimeout(resolve, 500));
      return [first, { png: canvas.toDataURL("image/png"), walkTime: window.pfavatar.walkTime }];
    });
    shots.forEach((shot, i) => fs.writeFileSync(path.join(out, `canvas_${"ab"[i]}.png`), Buffer.from(shot.png.split(",")[1], "base64")));
    report.walk_times = shots.map((shot) => shot.walkTime);
    await page.screenshot({ path: path.join(out, "page.png"), fullPage: true });
  } catch (err) {
    report.error = String(err);
  } finally {
    await browser.close();
  }
  console.log(JSON.stringify(report));
})();
