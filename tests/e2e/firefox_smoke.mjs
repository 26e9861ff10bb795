// The labeling page in Debian's firefox-esr, driven by puppeteer-core over WebDriver BiDi
// (Playwright's Python package needs its own patched Firefox; this needs none).
//
//   node tests/e2e/firefox_smoke.mjs <base url> <token> <fresh profile dir>
//
// Signs in by the token link, waits for the batch, judges the focused candidate with r and
// the next with a, and prints what it saw as one JSON line; the pytest checks the store.

import puppeteer from "puppeteer-core";

const [url, token, profile] = process.argv.slice(2);
const FIREFOX = process.env.FIREFOX ?? "/usr/bin/firefox-esr";
const watchdog = setTimeout(() => {
  console.error("firefox smoke: gave up after 90 s");
  process.exit(3);
}, 90_000);

const browser = await puppeteer.launch({
  browser: "firefox",
  executablePath: FIREFOX,
  headless: true,
  userDataDir: profile,
  protocolTimeout: 30_000,
  extraPrefsFirefox: {
    "media.autoplay.default": 0, // muted clips play, as in any browser
    "network.proxy.type": 0,
    "app.update.enabled": false,
  },
});
const out = { version: await browser.version(), errors: [] };
try {
  const page = await browser.newPage();
  page.on("pageerror", (error) => out.errors.push(String(error)));
  await page.setViewport({ width: 1280, height: 800 });
  await page.goto(`${url}/?token=${token}`, { waitUntil: "load" });
  out.url = page.url();
  await page.waitForFunction(() => document.querySelectorAll("#grid .card").length > 0, {
    timeout: 20_000,
  });
  await page.waitForFunction(() => document.activeElement?.classList.contains("card"), {
    timeout: 10_000,
  });
  out.cards = await page.evaluate(() => document.querySelectorAll("#grid .card").length);
  out.focusedFirst = await page.evaluate(
    () => document.activeElement === document.querySelector("#grid .card"),
  );
  // The focused clip: does Firefox decode the H.264 MP4 (it uses the system's libavcodec)?
  out.video = await page
    .waitForFunction(
      () => {
        const v = document.querySelector("#grid video");
        const seen = { readyState: v.readyState, error: v.error?.code ?? null };
        return (v.readyState >= 2 || v.error) && seen;
      },
      { timeout: 15_000 },
    )
    .then((handle) => handle.jsonValue())
    .catch(() =>
      page.evaluate(() => ({
        readyState: document.querySelector("#grid video").readyState,
        error: "timeout",
      })),
    );
  await page.keyboard.press("r");
  await page.waitForFunction(
    () => document.querySelectorAll("#grid .badge.reject").length === 1,
    { timeout: 10_000 },
  );
  out.focusAfterReject = await page.evaluate(() =>
    [...document.querySelectorAll("#grid .card")].indexOf(document.activeElement),
  );
  await page.keyboard.press("a");
  await page.waitForFunction(
    () => document.querySelectorAll("#grid .badge.accept").length === 1,
    { timeout: 10_000 },
  );
  // Wait until the server has answered both verdicts (the counter follows its numbers).
  await page.waitForFunction(
    () => {
      const text = document.querySelector("#counter").textContent;
      return text.includes("2 of 8 judged") && text.includes("3 more may be rejected");
    },
    { timeout: 10_000 },
  );
  out.counter = await page.evaluate(() => document.querySelector("#counter").textContent);
} finally {
  await browser.close();
  clearTimeout(watchdog);
}
console.log(JSON.stringify(out));
