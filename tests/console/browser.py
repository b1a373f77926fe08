"""Headless Debian chromium driven by Selenium, for the console's browser tests.

No browser or driver is ever downloaded: chromium and chromedriver come from the system
(tools/setup_browser.sh installs Debian's packages where it can), Selenium from
requirements.txt.  :func:`browser_problem` says why there is no browser, for the failure.
"""

import os
import shlex
import shutil
import tempfile

CHROMIUM = os.environ.get('AIRGAIT_CHROMIUM', '/usr/bin/chromium')
CHROMEDRIVER = os.environ.get('AIRGAIT_CHROMEDRIVER', '/usr/bin/chromedriver')
# Niceness of the browser: above the machine's other work, as an operator's browser on the
# control PC should run (README, "The operator's console").
BROWSER_NICE = -10
FLAGS = (
    '--headless',
    '--no-sandbox',
    '--disable-gpu',
    '--disable-quic',
    '--no-first-run',
    '--disable-background-networking',
    '--disable-component-update',
    '--disable-sync',
    '--disable-dev-shm-usage',
    '--window-size=1400,1350',
)


def browser_problem():
    """None if a browser can be driven here, else why not."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return 'selenium is not installed (requirements.txt)'
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.access(path, os.X_OK):
            return (
                f'{path} is missing: no browser could be installed here '
                '(tools/setup_browser.sh needs root and apt-get)'
            )
    return None


class Browser:
    """A fresh headless chromium profile; use as a context manager."""

    def __init__(self, page_load_timeout_s=30.0):
        self.timeout_s = page_load_timeout_s
        self.profile = None
        self.driver = None

    def __enter__(self):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile = tempfile.mkdtemp(prefix='airgait-chromium-')
        options = webdriver.ChromeOptions()
        options.binary_location = self._raised_priority_launcher()
        for flag in FLAGS:
            options.add_argument(flag)
        options.add_argument(f'--user-data-dir={self.profile}')
        self.driver = webdriver.Chrome(
            service=Service(executable_path=CHROMEDRIVER), options=options
        )
        self.driver.set_page_load_timeout(self.timeout_s)
        self.driver.set_script_timeout(self.timeout_s)
        return self.driver

    def _raised_priority_launcher(self):
        """A launcher running chromium (and so its renderers) at nice -10 where allowed.

        As the README's console section advises for a browser on the control PC itself:
        at normal priority, with both cores saturated by other work, it redrew 15.6 times
        a second against the page's 20 (21.6 at nice -10).  Without the privilege
        ``nice`` warns and runs it at normal priority.
        """
        path = os.path.join(self.profile, 'chromium-nice')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(f'#!/bin/sh\nexec nice -n {BROWSER_NICE} {shlex.quote(CHROMIUM)} "$@"\n')
        os.chmod(path, 0o755)
        return path

    def __exit__(self, *exc):
        try:
            if self.driver is not None:
                self.driver.quit()
        finally:
            shutil.rmtree(self.profile, ignore_errors=True)
        return False
