"""Frames of an episode: the contour and the measured path (error magnified, with a scale bar)
beside the contour error against time. Drawn with matplotlib's Agg canvas into an RGB array."""
import numpy as np

from ..kernels import layout as K
from ..sim.batch import metric_contour


class Renderer:
    def __init__(self, task, width_px: int = 800, height_px: int = 400) -> None:
        self.task = task
        self.size = (width_px / 100.0, height_px / 100.0)
        self._window = None

    def frame(self, index: int) -> np.ndarray:
        """An (H, W, 3) uint8 image of stage ``index``'s episode so far."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from ..viz.paths import error_magnification, scale_bar_um

        scenario = self.task.scenarios[index]
        contour = metric_contour(scenario.contour)  # a program's sharp path: what the error is measured against
        log = self.task.trajectory(index)
        fig = Figure(figsize=self.size, dpi=100)
        canvas = FigureCanvasAgg(fig)
        ax_path, ax_err = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
        curve = contour.point(np.linspace(0.0, contour.period, 1000))
        ax_path.plot(curve[:, 0], curve[:, 1], color="0.3", lw=0.8)
        span = float(np.ptp(curve, axis=0).max())
        if len(log):
            xy = log[:, [K.LOG_X, K.LOG_Y]]
            theta, dist = contour.closest(xy)
            foot = contour.point(theta)
            factor = error_magnification(contour, dist)
            drawn = foot + factor * (xy - foot)
            ax_path.plot(drawn[:, 0], drawn[:, 1], color="tab:red", lw=0.8)
            bar_um = scale_bar_um(span, factor)
            x0, y0 = curve[:, 0].min(), curve[:, 1].min() - 0.05 * span
            ax_path.plot([x0, x0 + factor * bar_um * 1e-3], [y0, y0], color="tab:blue", lw=3)
            ax_path.text(x0, y0 + 0.02 * span, f"{bar_um:g} um (error x{factor:g})", fontsize=7, color="tab:blue")
            ax_err.plot(log[:, K.LOG_T], 1e3 * log[:, K.LOG_ESTAR], lw=0.8, label="eps* (measured)")
            ax_err.plot(log[:, K.LOG_T], 1e3 * log[:, K.LOG_ESTAR_TRUE], lw=0.6, label="eps* (true table)")
            ax_err.plot(log[:, K.LOG_T], 1e3 * log[:, K.LOG_EPS], lw=0.6, alpha=0.7, label="CEE")
            ax_err.legend(fontsize=7, loc="upper right")
        ax_path.set_aspect("equal")
        ax_path.set_title(scenario.name, fontsize=8)
        ax_path.tick_params(labelsize=7)
        ax_err.set_xlim(0.0, scenario.feed.duration)
        ax_err.set_xlabel("t (s)", fontsize=8)
        ax_err.set_ylabel("contour error (um)", fontsize=8)
        ax_err.tick_params(labelsize=7)
        fig.tight_layout()
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig, ax = plt.subplots(figsize=self.size)
            ax.axis("off")
            self._window = (fig, ax.imshow(frame))
        else:
            self._window[1].set_data(frame)
        self._window[0].canvas.draw_idle()
        plt.pause(0.001)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
