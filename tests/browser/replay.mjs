// Drives a replay page in headless Chromium: loads it, moves the slider,
// checks that the agents move on screen, plays it, and fails on any error
// the page logs or any request it makes beyond its own file.
//
//   node tests/browser/replay.mjs PAGE.html SCREENSHOT.png
//
// CHROMIUM names the browser (default /usr/bin/chromium). Prints one JSON
// line of what it measured; exits non-zero with the reason on failure.

import { chromium } from "playwright-core";
import { pathToFileURL } from "node:url";

const [pagePath, screenshotPath] = process.argv.slice(2);
if (!pagePath || !screenshotPath) {
  console.error("usage: node replay.mjs PAGE.html SCREENSHOT.png");
  process.exit(2);
}

// The flags a closed network needs (no background connections, no QUIC).
const FLAGS = [
  "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
];

const problems = [];
const check = (ok, message) => { if (!ok) problems.push(message); };

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: FLAGS,
  timeout: 60_000,
});
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 1000 } });
  const logged = [];
  page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") logged.push(`console ${m.type()}: ${m.text()}`); });
  page.on("pageerror", (e) => logged.push(`uncaught: ${e.message}`));
  const url = pathToFileURL(pagePath).href;
  page.on("request", (r) => { if (r.url() !== url) logged.push(`request beyond the page: ${r.url()}`); });

  await page.goto(url, { waitUntil: "load" });
  await page.waitForFunction(() => window.dsmpcReplay !== undefined, null, { timeout: 30_000 });
  const steps = await page.evaluate(() => window.dsmpcReplay.steps());
  check(steps > 1, `the run has ${steps} steps`);
  const scene = page.locator("#scene");
  const before = await page.evaluate(() => window.dsmpcReplay.agentScreenPositions());
  const pixelsBefore = await scene.screenshot();

  // Move the slider: set it, then step it with the keyboard.
  const middle = Math.floor(steps / 2);
  await page.locator("#slider").fill(String(middle));
  const atMiddle = await page.evaluate(() => window.dsmpcReplay.step());
  check(atMiddle === middle, `slider set to ${middle}, page at step ${atMiddle}`);
  await page.locator("#slider").press("ArrowRight");
  const stepped = await page.evaluate(() => window.dsmpcReplay.step());
  check(stepped === middle + 1, `ArrowRight from ${middle} went to step ${stepped}`);
  const after = await page.evaluate(() => window.dsmpcReplay.agentScreenPositions());
  const moved = before.map(([x, y], i) => Math.hypot(after[i][0] - x, after[i][1] - y));
  check(Math.max(...moved) > 1, `no agent moved on screen (at most ${Math.max(...moved).toFixed(2)} px)`);
  const pixelsAfter = await scene.screenshot();
  check(!pixelsBefore.equals(pixelsAfter), "the scene's pixels did not change");

  // Play for a while at 4x and pause.
  await page.selectOption("#speed", "4");
  await page.click("#play");
  await page.waitForTimeout(800);
  await page.click("#play");
  const played = await page.evaluate(() => window.dsmpcReplay.step());
  check(played > stepped, `playing from step ${stepped} for 0.8 s reached step ${played}`);

  // The event list says something: the run's events, or that it has none.
  const events = await page.locator("#events li").count();
  check(events >= 1, "the event list is empty");

  // How long one frame takes to draw (scene, charts' cursors, clock).
  const frameMs = await page.evaluate(() => {
    const replay = window.dsmpcReplay, start = performance.now();
    for (let t = 0; t < 20; t++) replay.setStep(t);
    return (performance.now() - start) / 20;
  });

  await page.screenshot({ path: screenshotPath, fullPage: true });
  problems.push(...logged);
  console.log(JSON.stringify({ steps, middle, played, moved_max_px: Math.max(...moved), frame_ms: frameMs, logged: logged.length }));
} finally {
  await browser.close();
}
if (problems.length > 0) {
  console.error(problems.join("\n"));
  process.exit(1);
}
