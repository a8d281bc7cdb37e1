// Keeps one headless Chromium on a dashboard for a while (for overhead measurements and screenshots).
// Usage: node watch_dashboard.cjs URL SECONDS [SCREENSHOT.png]   (env PW_PREFIX as for dashboard_test.cjs)
"use strict";
const { createRequire } = require("module");
const path = require("path");
const req = createRequire(path.join(process.env.PW_PREFIX || __dirname, "noop.js"));
const { chromium } = req("playwright-core");

const [url, seconds, shot] = process.argv.slice(2);
(async () => {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
  });
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  await page.goto(url);
  const t0 = Date.now();
  await new Promise(r => setTimeout(r, 1000 * Number(seconds)));
  const loads = await page.evaluate(() => +(document.getElementById("panels").dataset.loads || 0));
  console.log(`watched ${((Date.now() - t0) / 1000).toFixed(1)} s, ${loads} panel images loaded`);
  if (shot) await page.screenshot({ path: shot, fullPage: true });
  await browser.close();
})().catch(e => { console.error("FAIL: " + e.message); process.exit(1); });
