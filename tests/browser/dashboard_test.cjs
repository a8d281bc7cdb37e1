// Browser test of the dashboard: headless Chromium (Debian's) driven by playwright-core loads the
// page of a running training, sees the panel image update, pauses (the step counter stops) and
// resumes (it moves again), and saves a screenshot.
// Usage: node dashboard_test.cjs URL SCREENSHOT.png   (env PW_PREFIX: folder holding node_modules/playwright-core)
"use strict";
const { createRequire } = require("module");
const path = require("path");
const req = createRequire(path.join(process.env.PW_PREFIX || __dirname, "noop.js"));
const { chromium } = req("playwright-core");

const [url, shot] = process.argv.slice(2);
const sleep = ms => new Promise(r => setTimeout(r, ms));

(async () => {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    // As root (CI) Chromium refuses to start with its sandbox.
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
  });
  let ok = false;
  try {
    const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    page.on("pageerror", e => { console.error("page error: " + e.message); process.exitCode = 1; });
    await page.goto(url);
    const loads = () => page.evaluate(() => +(document.getElementById("panels").dataset.loads || 0));
    const step = async () => Number(await page.textContent("#step"));
    await page.waitForFunction(() => +(document.getElementById("panels").dataset.loads || 0) >= 3, null, { timeout: 30000 });
    const nat = await page.evaluate(() => document.getElementById("panels").naturalWidth);
    if (!(nat > 0)) throw new Error("panel image has no pixels");
    console.log(`panels loaded ${await loads()} times, ${nat} px wide`);
    await page.waitForFunction(() => Number(document.getElementById("step").textContent) > 0, null, { timeout: 30000 });
    const s0 = await step();
    await sleep(1200);
    const s1 = await step();
    if (!(s1 > s0)) throw new Error(`step counter does not move while running: ${s0} -> ${s1}`);
    console.log(`running: step ${s0} -> ${s1}`);

    await page.click("#pause");
    await page.waitForFunction(() => document.getElementById("state").textContent === "paused", null, { timeout: 10000 });
    await sleep(800);
    const p0 = await step();
    const l0 = await loads();
    await sleep(1500);
    const p1 = await step();
    if (p1 !== p0) throw new Error(`step counter moved while paused: ${p0} -> ${p1}`);
    if (!((await loads()) > l0)) throw new Error("panel image stopped refreshing while paused");
    console.log(`paused: step stays at ${p0}`);

    await page.click("#resume");
    await page.waitForFunction(p => Number(document.getElementById("step").textContent) > p, p1, { timeout: 10000 });
    await sleep(600);
    const r1 = await step();
    if (!(r1 > p1)) throw new Error(`step counter does not move after resume: ${p1} -> ${r1}`);
    console.log(`resumed: step ${p1} -> ${r1}`);
    await page.waitForFunction(() => document.getElementById("errc") !== null);
    await sleep(700);
    await page.screenshot({ path: shot, fullPage: true });
    console.log("screenshot: " + shot);
    ok = true;
  } catch (e) {
    console.error("FAIL: " + e.message);
  } finally {
    await browser.close();
  }
  process.exit(ok && !process.exitCode ? 0 : 1);
})();
