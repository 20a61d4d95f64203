// Browser test of `ikt view` in a real headless Chromium, driven by playwright-core.
// Usage: node viewer-test.mjs LIVE_URL REPLAY_URL SCREENSHOT EXPECTED_ROBOTS BIG_REPLAY_URL BIG_FRAMES
import { chromium } from "playwright-core";
import { statSync, readFileSync } from "node:fs";

const [live, replay, shot, robots, big, bigFrames] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: "/usr/bin/chromium",
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
let failed = 0, passed = 0;
const check = (ok, what) => { if (ok) { passed++; console.log(`viewer: ok: ${what}`); } else { failed++; console.log(`viewer: FAILED: ${what}`); } };
try {
  const page = await browser.newPage();
  await page.goto(live);
  await page.waitForFunction((n) => window.viewer.robots === n && window.viewer.tick > 0, Number(robots), { timeout: 30000 });
  const s = await page.evaluate(() => ({ robots: window.viewer.robots, tick: window.viewer.tick,
    domRobots: document.getElementById("robots").textContent, domTick: document.getElementById("tick").textContent }));
  check(s.robots === Number(robots) && s.domRobots === robots, `robots drawn: ${s.robots} (DOM ${s.domRobots}), expected ${robots}`);
  check(String(s.tick) === s.domTick && s.tick > 0, `tick shown ${s.domTick} matches the page state ${s.tick}`);
  // Hovering a robot shows its range, its knowledge and its tree.
  const at = await page.evaluate(() => ({ n: Object.keys(window.viewer.trees).length }));
  check(at.n === Number(robots), `the page knows every robot's tree (${at.n})`);
  await page.evaluate(() => { selectFirst(); });
  const info = await page.evaluate(() => document.getElementById("info").textContent);
  check(info.includes("T_ikt") && info.includes("Selector") && info.includes("knows:"), "a selected robot shows its tree and known colours");
  // Keeping up: frames delivered to the page vs frames produced by the run, over 5 s.
  const stats = async () => (await (await fetch(new URL("/stats", live))).json()).produced;
  // (Read the page's count after the producer's: frames still in flight at
  // that moment are waited for, bounded, rather than allowed for by a margin
  // that a loaded machine exceeds.)
  const [f0, p0] = [await page.evaluate(() => window.viewer.frames), await stats()];
  await page.waitForTimeout(5000);
  const p1 = await stats();
  const want = f0 + (p1 - p0);
  await page.waitForFunction((w) => window.viewer.frames >= w, want, { timeout: 10000 }).catch(() => {});
  const f1 = await page.evaluate(() => window.viewer.frames);
  const lagged = await page.evaluate(() => window.viewer.lagged);
  console.log(`viewer: ${((p1 - p0) / 5).toFixed(0)} frames/s produced, ${((f1 - f0) / 5).toFixed(0)} delivered, ${lagged} skipped`);
  check(f1 >= want && lagged === 0, "the page keeps up with the telemetry: every frame produced arrives, none skipped");
  // What a person reads: a rate once it can be computed, never Infinity or NaN.
  const tpsText = await page.evaluate(() => document.getElementById("tps").textContent);
  check(/^\d+$/.test(tpsText) && Number(tpsText) > 0, `ticks/s shown as a number after 5 s: "${tpsText}"`);
  // A page opened late shows the run from its start, not from the moment it opened.
  const late = await browser.newPage();
  await late.goto(live);
  await late.waitForFunction(() => window.viewer.frames > 0, null, { timeout: 30000 });
  const lt = await late.evaluate(() => ({ first: window.viewer.history.length ? window.viewer.history[0].tick : -1,
    n: window.viewer.history.length, tick: window.viewer.tick, tps: document.getElementById("tps").textContent }));
  check(lt.first >= 0 && lt.first <= 20 && lt.n > 10, `a late page's charts start at tick ${lt.first} (${lt.n} points, the run at tick ${lt.tick})`);
  check(!/Infinity|NaN/.test(lt.tps), `a late page's first ticks/s reads "${lt.tps}", not Infinity`);
  await late.close();
  await page.screenshot({ path: shot });
  const png = readFileSync(shot);
  check(png.length > 1000 && png.subarray(1, 4).toString() === "PNG", `screenshot ${shot} (${statSync(shot).size} bytes of PNG)`);
  // A recording with a broken line: the page says so instead of going blank.
  const r = await browser.newPage();
  await r.goto(replay);
  await r.waitForFunction(() => window.viewer.errors > 0 && window.viewer.frames > 0, null, { timeout: 30000 });
  const b = await r.evaluate(() => document.getElementById("banner").textContent);
  check(/did not parse|bad telemetry/.test(b), `a bad frame is shown on the page: "${b}"`);
  // Robot groups: the legend names each with its robots, hover names a robot's group.
  const legend = await r.evaluate(() => document.getElementById("groups").textContent);
  check(/scouts \(2, ids 6-7/.test(legend) && /sorter \(1, ids 9-9/.test(legend) && legend.includes("ignorant (6"),
    `the legend lists the run's groups: "${legend}"`);
  await r.evaluate(() => { selectFirst(); });
  const ri = await r.evaluate(() => document.getElementById("info").textContent);
  check(/group: ignorant/.test(ri), `a selected robot names its group: "${ri.split("\n").slice(0, 2).join(" / ")}"`);
  await r.waitForFunction(() => window.viewer.ended, null, { timeout: 30000 });
  const endText = await r.evaluate(() => document.getElementById("banner").textContent);
  check(/the run ended at tick \d+/.test(endText), `the end of a run is shown on the page: "${endText}"`);
  // 1 000 robots, replayed at 30 frames/s: every frame reaches the page.
  const g = await browser.newPage();
  const t0 = Date.now();
  await g.goto(big);
  await g.waitForFunction(() => window.viewer.ended, null, { timeout: 60000 });
  const gs = await g.evaluate(() => ({ frames: window.viewer.frames, lagged: window.viewer.lagged, robots: window.viewer.robots, errors: window.viewer.errors }));
  const secs = (Date.now() - t0) / 1000;
  console.log(`viewer: 1000 robots: ${gs.frames} of ${bigFrames} frames in ${secs.toFixed(1)} s (${(gs.frames / secs).toFixed(0)} frames/s), ${gs.lagged} skipped`);
  check(gs.robots === 1000 && gs.errors === 0 && gs.lagged === 0 && gs.frames === Number(bigFrames), "the page keeps up with 1000 robots");
  await g.screenshot({ path: shot.replace(".png", "-1000.png") });
} catch (e) {
  failed++;
  console.log(`viewer: FAILED: ${e.message}`);
} finally {
  await browser.close();
}
console.log(`viewer: ${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
