// 3Dconnexion SpaceMouse over WebHID (shared/reference/spacemouse.md).
//
// WebHID's `inputreport` event gives the report id apart and `event.data` WITHOUT the report-id byte:
//   report 1, 6 bytes  (older devices):          translation x, y, z   int16 LE at 0, 2, 4
//   report 2, 6 bytes  (older devices):          rotation rx, ry, rz   int16 LE at 0, 2, 4
//   report 1, 12 bytes (newer wireless/Pro/...): translation at 0, 2, 4 and rotation at 6, 8, 10
//   report 3:                                    buttons, a little-endian bitmask
// Values span about ±350 (device units).

export const SPACEMOUSE_VENDOR_IDS = [0x256f, 0x046d];
export const FULL_SCALE = 350;

export function emptySpaceMouseState() {
  return { translation: [0, 0, 0], rotation: [0, 0, 0], buttons: 0 };
}

function axes3(view, offset) {
  return [view.getInt16(offset, true), view.getInt16(offset + 2, true), view.getInt16(offset + 4, true)];
}

// Pure: returns the new state after one report; an unknown or short report returns `state` unchanged.
export function parseSpaceMouseReport(reportId, dataView, state) {
  const next = {
    translation: state.translation.slice(),
    rotation: state.rotation.slice(),
    buttons: state.buttons,
  };
  const n = dataView.byteLength;
  if (reportId === 1 && n >= 6) {
    next.translation = axes3(dataView, 0);
    if (n >= 12) next.rotation = axes3(dataView, 6);
    return next;
  }
  if (reportId === 2 && n >= 6) {
    next.rotation = axes3(dataView, 0);
    return next;
  }
  if (reportId === 3 && n >= 1) {
    let bits = 0;
    for (let i = Math.min(n, 4) - 1; i >= 0; i--) bits = bits * 256 + dataView.getUint8(i);
    next.buttons = bits;
    return next;
  }
  return state;
}

// Device axes → world twist: device x right, y toward the user, z down (HID convention), so the world
// (z up, y away from the operator) takes x, −y, −z; the same for the rotations. A deadband removes drift.
export function spaceMouseTwist(state, { maxLinear, maxAngular, deadband = 0.08 }) {
  const scale = (v) => {
    const u = Math.max(-1, Math.min(1, v / FULL_SCALE));
    return Math.abs(u) < deadband ? 0 : u;
  };
  const [tx, ty, tz] = state.translation.map(scale);
  const [rx, ry, rz] = state.rotation.map(scale);
  const z = (v) => v + 0; // −0 → 0
  return {
    linear: [tx * maxLinear, -ty * maxLinear, -tz * maxLinear].map(z),
    angular: [rx * maxAngular, -ry * maxAngular, -rz * maxAngular].map(z),
  };
}

export function isZeroTwist(t) {
  return t.linear.every((v) => v === 0) && t.angular.every((v) => v === 0);
}
