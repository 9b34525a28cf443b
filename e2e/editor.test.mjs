// End-to-end test of the browser editor: a real `spacetime serve` and
// Debian's Chromium driven by playwright-core. Run by cli/tests/e2e.rs
// (`cargo test`), which passes the binary in SPACETIME_BIN.
//
// Opens the page, drags the left hand at a frame, waits for the refit,
// then checks through the HTTP API that the pinned joint reached its
// target and that the view changed; then Undo removes the pin.
import { spawn } from 'node:child_process';
import { createInterface } from 'node:readline';
import { chromium } from 'playwright-core';

const bin = process.env.SPACETIME_BIN;
const browserPath = process.env.CHROMIUM || '/usr/bin/chromium';
if (!bin) throw new Error('SPACETIME_BIN is not set');

function fail(msg) {
  throw new Error(msg);
}

async function startServer() {
  // With SPACETIME_ROBOT (a URDF) the page can show the robot too.
  const robotArgs = process.env.SPACETIME_ROBOT ? ['--robot', process.env.SPACETIME_ROBOT] : [];
  const child = spawn(bin, ['serve', '--example', '--port', '0', ...robotArgs], { stdio: ['ignore', 'pipe', 'inherit'] });
  const rl = createInterface({ input: child.stdout });
  const line = await new Promise((resolve, reject) => {
    rl.once('line', resolve);
    child.once('exit', (code) => reject(new Error(`spacetime serve exited with ${code}`)));
  });
  const url = line.split(/\s+/).find((w) => w.startsWith('http://'));
  if (!url) fail(`no URL in: ${line}`);
  return { child, url: url.replace(/\/$/, '') };
}

const server = await startServer();
// playwright-core starts Chromium with a new empty profile of its own.
const browser = await chromium.launch({
  executablePath: browserPath,
  headless: true,
  args: [
    '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
  ],
});
try {
  const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(server.url + '/');
  await page.waitForFunction(() => window.editor && window.editor.ready, null, { timeout: 30000 });
  const frame = 120;
  await page.evaluate((f) => window.editor.setFrame(f), frame);
  const view = page.locator('#view');
  const before = await view.screenshot();

  const { joint, start, height, session } = await page.evaluate(() => {
    const e = window.editor;
    const j = e.clip.joints.indexOf('LeftHand');
    return { joint: j, start: e.screenOf(j), height: e.clip.height, session: e.state.session };
  });
  if (joint < 0 || !start) fail('no LeftHand on screen');
  await page.mouse.move(start.x, start.y);
  await page.mouse.down();
  for (let k = 1; k <= 12; k++) {
    await page.mouse.move(start.x + 5 * k, start.y - 3 * k);
    await page.waitForTimeout(15);
  }
  await page.mouse.up();
  await page.waitForFunction(
    () => !window.editor.busy && window.editor.state.pins.length === 1,
    null,
    { timeout: 30000 },
  );
  const pin = await page.evaluate(() => window.editor.state.pins[0]);
  if (pin.joint !== 'LeftHand' || pin.frames[0] !== frame || pin.frames[1] !== frame + 1) {
    fail(`unexpected pin ${JSON.stringify(pin)}`);
  }
  // Through the API, not the page: where is the hand now?
  const joints = await (await fetch(`${server.url}/api/sessions/${session}/joints?frame=${frame}`)).json();
  const hand = joints.joints[joint].position;
  const d = Math.hypot(...hand.map((v, i) => v - pin.position[i]));
  if (!(d < 1e-3 * height)) fail(`the hand is ${d} from its pin target`);
  // The drag really moved the target away from where the hand was.
  const clip = await (await fetch(`${server.url}/api/clip`)).json();
  const k = 3 * (frame * clip.points_per_frame + joint);
  const moved = Math.hypot(...pin.position.map((v, i) => v - clip.original[k + i]));
  if (!(moved > 0.02 * height)) fail(`the drag moved the target only ${moved}`);
  const after = await view.screenshot();
  if (before.equals(after)) fail('the view did not change after the edit');
  // The levels table names each level's worst frame; a click goes there.
  const worst = await page.evaluate(() => window.editor.state.fit.levels[0].max_error_frame);
  if (!Number.isInteger(worst)) fail(`level 1 has no worst frame: ${worst}`);
  await page.evaluate((w) => window.editor.setFrame(w === 0 ? 1 : 0), worst);
  await page.locator('#levels-table tbody tr').first().locator('button.frame-link').click();
  const now = await page.evaluate(() => window.editor.frame);
  if (now !== worst) fail(`clicking the worst frame ${worst} went to ${now}`);

  // A second tab has its own session, untouched by the first's edit.
  const page2 = await browser.newPage({ viewport: { width: 900, height: 600 } });
  await page2.goto(server.url + '/');
  await page2.waitForFunction(() => window.editor && window.editor.ready, null, { timeout: 30000 });
  const other = await page2.evaluate(() => ({ session: window.editor.state.session, pins: window.editor.state.pins.length }));
  if (other.session === session || other.pins !== 0) fail(`second tab: ${JSON.stringify(other)}`);

  // The robot box (serve --robot): checked, the page fetches the robot
  // of the edited motion and draws it; the view changes.
  let robotNote = 'no robot';
  if (process.env.SPACETIME_ROBOT) {
    if (await page.locator('#robot-row').isHidden()) fail('the robot box is hidden with --robot');
    const plain = await view.screenshot();
    await page.check('#robot');
    await page.waitForFunction(
      () => window.editor.robot && window.editor.robot.revision === window.editor.state.revision,
      null,
      { timeout: 30000 },
    );
    const withRobot = await view.screenshot();
    if (plain.equals(withRobot)) fail('the view did not change with the robot shown');
    robotNote = `the robot (${await page.evaluate(() => window.editor.robot.model)}) drawn`;
  }

  // Undo from the page: the pin goes, in the page and on the server.
  await page.click('#undo');
  await page.waitForFunction(() => !window.editor.busy && window.editor.state.pins.length === 0, null, { timeout: 30000 });
  const st = await (await fetch(`${server.url}/api/sessions/${session}?points=0`)).json();
  if (st.pins.length !== 0) fail('the server still has the pin after Undo');
  if (errors.length) fail(`page errors: ${errors.join('; ')}`);
  console.log(`e2e ok: hand ${d.toExponential(2)} from its target (moved ${moved.toFixed(1)}), view changed, the worst-frame link went to frame ${worst}, a second tab had its own session, undo removed the pin, ${robotNote}`);
} finally {
  await browser.close();
  server.child.kill();
}

