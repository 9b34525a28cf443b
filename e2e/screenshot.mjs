// The README's picture of the editor: `node screenshot.mjs URL OUT.png`
// against `spacetime serve --example`; drags the left hand at frame 120.
import { chromium } from 'playwright-core';
const [url, out] = process.argv.slice(2);
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox','--disable-gpu','--disable-quic','--no-first-run','--disable-background-networking','--disable-component-update','--disable-sync'] });
const page = await browser.newPage({ viewport: { width: 1300, height: 800 } });
await page.goto(url);
await page.waitForFunction(() => window.editor && window.editor.ready);
await page.evaluate(() => window.editor.setFrame(120));
const j = await page.evaluate(() => { const e = window.editor; const j = e.clip.joints.indexOf('LeftHand'); return e.screenOf(j); });
await page.mouse.move(j.x, j.y); await page.mouse.down();
for (let k = 1; k <= 10; k++) { await page.mouse.move(j.x + 3*k, j.y - 4*k); await page.waitForTimeout(20); }
await page.mouse.up();
await page.waitForFunction(() => !window.editor.busy && window.editor.state.pins.length === 1);
await page.screenshot({ path: out });
await browser.close();
