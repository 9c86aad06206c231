#!/usr/bin/env python3
"""rostest: rviz under Xvfb with rviz/human.rviz and the answer panel, the clip renderer and the query markers of
two cartpole queries. A screenshot is not blank and shows the panel; its 3D view is not an empty grid: the model's
colours are there, on the left and on the right (both segments replayed); a click on "First better" and one on
"Second better", found on the screenshot by their colours, deliver FIRST and SECOND answers, marked with the
panel's answerer, to the preference server's dataset. With ~screenshot set, the screenshot is saved there."""
import os
import subprocess
import tempfile
import time
import unittest

import rospkg
import rospy
import rostest
from hsbc_alignment.msg import ClipList
from hsbc_testing import answers, cartpole_segments, submit_tiny_queries, wait_for

PKG = "hsbc_alignment"
# the buttons' flat colours (green First, blue Second): found by which channel dominates, whatever the style's shading
def greenish(r, g, b):
    return g > r + 50 and g > b + 50


def blueish(r, g, b):
    return b > r + 100 and b > g + 50


# the cartpole's cart and pole (material .7 .5 .3), however lit: red over green over blue
def modelish(r, g, b):
    return r > g + 20 and g > b + 20 and r > 80


VIEW_BACKGROUND = (48, 48, 48)  # rviz/human.rviz's Background Color: only the 3D view has it
SCREEN = (1280, 800)
WINDOW = (1200, 760)  # rviz/human.rviz's window geometry, at 0, 0


def screenshot(display, tries=20):
    """The screen as (width, height, rgb bytes), through xwd and ImageMagick. xwd can fail while a client is
    mapping its windows (seen under load): it is asked again, up to `tries` times."""
    for attempt in range(tries):
        r = subprocess.run(["xwd", "-root", "-silent", "-display", display], capture_output=True)
        if r.returncode == 0:
            break
        assert attempt + 1 < tries, "xwd failed %d times: %s" % (tries, r.stderr.decode(errors="replace"))
        time.sleep(0.5)
    xwd = r.stdout
    rgb = subprocess.run(["convert", "xwd:-", "-depth", "8", "rgb:-"], input=xwd, check=True, capture_output=True).stdout
    w, h = SCREEN
    assert len(rgb) == w * h * 3, "a screenshot of %d bytes" % len(rgb)
    return w, h, rgb


def find_colour(shot, test, exclude=None):
    """Centre (median) of the pixels that pass test(r, g, b) -- a flat button --, or None when too few do. Pixels
    in the box exclude (x0, y0, x1, y1: the 3D view, where the model's rails may look blue) do not count."""
    w, h, px = shot
    xs, ys = [], []
    x0, y0, x1, y1 = exclude or (-1, -1, -1, -1)
    for y in range(0, h, 2):
        row = y * w * 3
        for x in range(0, w, 2):
            i = row + x * 3
            if test(px[i], px[i + 1], px[i + 2]) and not (x0 <= x <= x1 and y0 <= y <= y1):
                xs.append(x)
                ys.append(y)
    if len(xs) < 200:
        return None
    xs.sort()
    ys.sort()
    return xs[len(xs) // 2], ys[len(ys) // 2]


def view_area(shot):
    """Bounding box (x0, y0, x1, y1) of the 3D view, or None: the columns and rows where at least a third of the
    pixels have its background colour (a clip or an icon may have a few such pixels elsewhere)."""
    w, h, px = shot
    cols, rows = [0] * w, [0] * h
    for y in range(0, h, 2):
        row = y * w * 3
        for x in range(0, w, 2):
            i = row + x * 3
            if (px[i], px[i + 1], px[i + 2]) == VIEW_BACKGROUND:
                cols[x] += 1
                rows[y] += 1
    xs = [x for x in range(w) if cols[x] > h // 6]
    ys = [y for y in range(h) if rows[y] > w // 6]
    if not xs or not ys:
        return None
    return min(xs), min(ys), max(xs), max(ys)


def model_pixels(shot, area):
    """How many pixels (of every other row and column) of the model's colours lie in the left and right halves of
    the area."""
    w, h, px = shot
    x0, y0, x1, y1 = area
    mid = (x0 + x1) // 2
    left = right = 0
    for y in range(y0, y1 + 1, 2):
        row = y * w * 3
        for x in range(x0, x1 + 1, 2):
            i = row + x * 3
            if modelish(px[i], px[i + 1], px[i + 2]):
                if x < mid:
                    left += 1
                else:
                    right += 1
    return left, right


def top_of_left_copy(shot, area):
    """The highest row of the model's colours in the left half of the area (the first segment's pole up: small)."""
    w, h, px = shot
    x0, y0, x1, y1 = area
    for y in range(y0, y1 + 1, 2):
        row = y * w * 3
        for x in range(x0, (x0 + x1) // 2, 2):
            i = row + x * 3
            if modelish(px[i], px[i + 1], px[i + 2]):
                return y
    return h


def save_png(display, area, path, shots=12):
    """Saves the rviz window as a PNG: of a few screenshots over a loop of the replay, the one where the first
    segment's pole is highest (the README's picture)."""
    best = None
    for _ in range(shots):
        xwd = subprocess.run(["xwd", "-root", "-silent", "-display", display], check=True, capture_output=True).stdout
        rgb = subprocess.run(["convert", "xwd:-", "-depth", "8", "rgb:-"], input=xwd, check=True,
                             capture_output=True).stdout
        top = top_of_left_copy((SCREEN[0], SCREEN[1], rgb), area)
        if best is None or top < best[0]:
            best = (top, xwd)
        time.sleep(0.1)
    subprocess.run(["convert", "xwd:-", "-crop", "%dx%d+0+0" % WINDOW, "+repage", "-strip", "png:" + path],
                   input=best[1], check=True, capture_output=True)


def stop(proc):
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class RvizPanel(unittest.TestCase):
    def test_screenshot_and_clicks_answer(self):
        dataset = rospy.get_param("~dataset")
        self.assertTrue(submit_tiny_queries(2, 4, 0.75, segments=cartpole_segments).success)
        clips = []  # the panel shows a query once its clip is rendered
        sub = rospy.Subscriber("/clip_renderer/ready", ClipList, lambda m: clips.append([c.query_id for c in m.clips]))

        # Xvfb picks a free display and writes its number to the pipe once it accepts clients
        rfd, wfd = os.pipe()
        xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(wfd), "-screen", "0", "%dx%dx24" % SCREEN, "-nolisten", "tcp"],
                                pass_fds=(wfd,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(wfd)
        with os.fdopen(rfd) as f:
            number = f.readline().strip()
        self.assertTrue(number.isdigit(), "Xvfb did not start")
        display = ":" + number
        env = dict(os.environ, DISPLAY=display, USER="rviz_tester")
        config = os.path.join(rospkg.RosPack().get_path(PKG), "rviz", "human.rviz")
        rviz = None
        log = tempfile.NamedTemporaryFile(prefix="rviz_panel_", suffix=".log", delete=False)
        try:
            # the panel shows the first query: its green button is there once rviz has drawn. rviz under Xvfb has
            # once come up without drawing within 90 s (in a full test run): it is then started a second time, and
            # a failure reports how rviz ended and the end of its output.
            first, tries = None, []
            for attempt in range(2):
                rviz = subprocess.Popen(["rosrun", "rviz", "rviz", "-d", config], env=env, stdout=log,
                                        stderr=subprocess.STDOUT)
                first = wait_for(lambda: find_colour(screenshot(display), greenish), 90)
                if first is not None:
                    break
                tries.append("attempt %d: rviz %s" % (attempt + 1, "still running" if rviz.poll() is None
                                                     else "exited with %s" % rviz.returncode))
                stop(rviz)
                rviz = None
            if first is None:
                log.flush()
                with open(log.name, errors="replace") as f:
                    self.fail("no 'First better' button on the screen (%s); rviz's output ends:\n%s" %
                              ("; ".join(tries), f.read()[-2000:]))
            self.assertTrue(wait_for(lambda: clips and sorted(clips[-1]) == [0, 1], 120), "the clips were not rendered")
            sub.unregister()
            time.sleep(2.0)  # the panel shows the query, the Image display its clip
            shot = screenshot(display)
            w, h, px = shot
            sample = px[::97]
            mean = sum(sample) / len(sample)
            std = (sum((v - mean) ** 2 for v in sample) / len(sample)) ** 0.5
            self.assertGreater(std, 20, "a blank screenshot")

            # the 3D view replays both segments: the model's colours on its left and on its right, not an empty grid
            def replayed():
                s = screenshot(display)
                area = view_area(s)
                return area and min(model_pixels(s, area)) >= 50 and (s, area)
            seen = wait_for(replayed, 30)
            if not seen:
                area = view_area(shot)
                self.fail("the 3D view (%s) does not show both segments: model pixels left, right %s" %
                          (area, model_pixels(shot, area) if area else "-"))
            shot, area = seen
            self.assertGreater(area[2] - area[0], WINDOW[0] // 3, "a narrow 3D view: %s" % (area,))
            if rospy.get_param("~screenshot", ""):
                save_png(display, area, rospy.get_param("~screenshot"))

            subprocess.run(["xdotool", "mousemove", str(first[0]), str(first[1]), "click", "1"], env=env, check=True)
            self.assertTrue(wait_for(lambda: len(answers(dataset)) == 1, 20), "the click delivered no answer")
            self.assertEqual(answers(dataset)[0], (0, "FIRST", "rviz_tester"))

            second = find_colour(screenshot(display), blueish, exclude=area)
            self.assertIsNotNone(second, "no 'Second better' button")
            subprocess.run(["xdotool", "mousemove", str(second[0]), str(second[1]), "click", "1"], env=env, check=True)
            self.assertTrue(wait_for(lambda: len(answers(dataset)) == 2, 20), "the second click delivered no answer")
            self.assertEqual(answers(dataset)[1], (1, "SECOND", "rviz_tester"))
            # nothing is pending now: the buttons are disabled, a click delivers nothing
            time.sleep(1.0)
            subprocess.run(["xdotool", "mousemove", str(first[0]), str(first[1]), "click", "1"], env=env, check=True)
            time.sleep(1.0)
            self.assertEqual(len(answers(dataset)), 2)
        finally:
            if rviz is not None:
                stop(rviz)
            xvfb.terminate()
            xvfb.wait(timeout=20)
            log.close()
            os.unlink(log.name)


if __name__ == "__main__":
    rospy.init_node("test_rviz_panel")
    rostest.rosrun(PKG, "rviz_panel_checks", RvizPanel)
