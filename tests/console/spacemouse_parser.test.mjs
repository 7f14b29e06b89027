// node --test: the WebHID report parser on report bytes of both SpaceMouse families.
// Bytes are event.data as WebHID delivers it (no report-id byte), laid out as spacenavd's dev_usb_linux.c
// and the hidapi captures in shared/reference/spacemouse.md describe: int16 little-endian axes.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  emptySpaceMouseState,
  isZeroTwist,
  parseSpaceMouseReport,
  spaceMouseTwist,
} from "../../console/static/spacemouse.js";

const view = (bytes) => new DataView(Uint8Array.from(bytes).buffer);

// Older family (SpaceNavigator 046d:c626): report 1 translation, report 2 rotation, 6 bytes each.
// x = +120 (0x0078), y = -35 (0xffdd), z = +350 (0x015e)
const OLD_T = [0x78, 0x00, 0xdd, 0xff, 0x5e, 0x01];
// rx = -350 (0xfea2), ry = +1 (0x0001), rz = -2 (0xfffe)
const OLD_R = [0xa2, 0xfe, 0x01, 0x00, 0xfe, 0xff];
// Newer family (SpaceMouse Wireless 256f:c62e): report 1 with all six axes, 12 bytes.
const NEW_1 = [...OLD_T, ...OLD_R];
// report 3: buttons 0 and 1 pressed (bitmask), then button 12 alone
const BUTTONS_01 = [0x03, 0x00, 0x00, 0x00];
const BUTTON_12 = [0x00, 0x10];

test("older devices: separate translation and rotation reports", () => {
  let s = emptySpaceMouseState();
  s = parseSpaceMouseReport(1, view(OLD_T), s);
  assert.deepEqual(s.translation, [120, -35, 350]);
  assert.deepEqual(s.rotation, [0, 0, 0]);
  s = parseSpaceMouseReport(2, view(OLD_R), s);
  assert.deepEqual(s.translation, [120, -35, 350], "a rotation report keeps the translation");
  assert.deepEqual(s.rotation, [-350, 1, -2]);
});

test("newer devices: one combined report, rotation at bytes 6-11", () => {
  const s = parseSpaceMouseReport(1, view(NEW_1), emptySpaceMouseState());
  assert.deepEqual(s.translation, [120, -35, 350]);
  assert.deepEqual(s.rotation, [-350, 1, -2]);
});

test("buttons report is a little-endian bitmask", () => {
  let s = parseSpaceMouseReport(3, view(BUTTONS_01), emptySpaceMouseState());
  assert.equal(s.buttons, 0b11);
  s = parseSpaceMouseReport(3, view(BUTTON_12), s);
  assert.equal(s.buttons, 1 << 12);
  assert.deepEqual(s.translation, [0, 0, 0]);
});

test("parser is pure and ignores unknown or short reports", () => {
  const s0 = emptySpaceMouseState();
  const s1 = parseSpaceMouseReport(1, view(NEW_1), s0);
  assert.deepEqual(s0, emptySpaceMouseState(), "input state not mutated");
  assert.equal(parseSpaceMouseReport(7, view(NEW_1), s1), s1);
  assert.equal(parseSpaceMouseReport(1, view([1, 2, 3]), s1), s1);
  assert.equal(parseSpaceMouseReport(2, view([]), s1), s1);
});

test("twist: scaled to the caps, axes flipped to the world, deadband at rest", () => {
  const s = parseSpaceMouseReport(1, view(NEW_1), emptySpaceMouseState());
  const t = spaceMouseTwist(s, { maxLinear: 0.1, maxAngular: 0.5 });
  assert.ok(Math.abs(t.linear[0] - 0.1 * 120 / 350) < 1e-12);
  assert.ok(Math.abs(t.linear[1] - 0.1 * 35 / 350) < 1e-12);
  assert.ok(Math.abs(t.linear[2] + 0.1) < 1e-12, "full deflection down is the full cap, world −z");
  assert.ok(Math.abs(t.angular[0] + 0.5) < 1e-12);
  assert.equal(t.angular[1], 0, "±1 count is inside the deadband");
  assert.equal(t.angular[2], 0);
  const huge = { translation: [32767, 0, 0], rotation: [0, 0, 0], buttons: 0 };
  assert.equal(spaceMouseTwist(huge, { maxLinear: 0.1, maxAngular: 0.5 }).linear[0], 0.1, "never above the cap");
  assert.ok(isZeroTwist(spaceMouseTwist(emptySpaceMouseState(), { maxLinear: 0.1, maxAngular: 0.5 })));
});
