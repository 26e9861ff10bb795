"""The labeling page: served at ``/`` to a signed-in browser, a sign-in form otherwise, and
its static files with the right content types; the ES modules parse."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest
from fastapi.testclient import TestClient

from server.pages import FRONTEND

MODULES = sorted(FRONTEND.glob("*.js"))


def test_signed_in_browser_gets_the_labeling_page(client, admin_token):
    browser = TestClient(client.app)
    browser.get(f"/?token={admin_token}")  # the link sets the cookie, then redirects to /
    page = browser.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/static/app.js">' in page.text
    assert 'id="grid"' in page.text and "/docs" in page.text


def test_without_a_cookie_the_sign_in_form_is_served(client):
    anonymous = TestClient(client.app)
    page = anonymous.get("/")
    assert page.status_code == 401
    assert '<form method="get" action="/">' in page.text and 'name="token"' in page.text
    assert "app.js" not in page.text


def test_the_form_signs_in_and_a_bad_token_says_so(client, make_labeler):
    browser = TestClient(client.app)
    bad = browser.get("/", params={"token": "not-a-token"})
    assert bad.status_code == 401 and "not valid" in bad.text and 'name="token"' in bad.text
    token = make_labeler("ada")
    assert browser.get("/", params={"token": f" {token} "}).status_code == 200  # pasted
    assert browser.get("/api/me").json()["name"] == "ada"


def test_sign_out_clears_the_cookie(client, admin_token):
    browser = TestClient(client.app)
    browser.get(f"/?token={admin_token}")
    out = browser.post("/signout", follow_redirects=False)
    assert out.status_code == 303 and out.headers["location"] == "/"
    assert browser.get("/").status_code == 401
    assert browser.get("/api/me").status_code == 401


@pytest.mark.parametrize(
    ("name", "content_type"),
    [
        ("app.js", "text/javascript"),
        ("labeling.js", "text/javascript"),
        ("style.css", "text/css"),
        ("index.html", "text/html"),
    ],
)
def test_static_files_have_their_content_types(client, name, content_type):
    response = TestClient(client.app).get(f"/static/{name}")  # no secrets: no token needed
    assert response.status_code == 200
    assert response.headers["content-type"].split(";")[0] == content_type
    assert response.content == (FRONTEND / name).read_bytes()


def test_static_files_stay_in_the_frontend_folder(client):
    anonymous = TestClient(client.app)
    assert anonymous.get("/static/../server/settings.py").status_code == 404
    assert anonymous.get("/static/missing.js").status_code == 404


def test_every_module_the_page_imports_is_there():
    imported = {"app.js"}
    for module in MODULES:
        for line in module.read_text().splitlines():
            if line.startswith("import ") and ' from "./' in line:
                imported.add(line.split('"./')[1].split('"')[0])
    assert imported <= {m.name for m in MODULES}


def node_check(source: str) -> subprocess.CompletedProcess[str]:
    """``node --check`` as an ES module: on a ``.js`` path node may skip the check (exit 0)."""
    return subprocess.run(
        ["node", "--input-type=module", "--check"],
        input=source,
        capture_output=True,
        text=True,
        timeout=30,
    )


needs_node = pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")


@needs_node
@pytest.mark.parametrize("module", MODULES, ids=lambda p: p.name)
def test_modules_parse(module):
    result = node_check(module.read_text())
    assert result.returncode == 0, result.stderr


@needs_node
def test_the_parse_check_catches_a_syntax_error():
    assert node_check('import { a } from "./b.js";\nexport function f( {\n').returncode != 0


def test_without_the_frontend_files_the_api_still_serves(
    settings, admin_token, tmp_path, monkeypatch
):
    import server.pages
    from server.app import create_app

    monkeypatch.setattr(server.pages, "FRONTEND", tmp_path / "nowhere")
    with TestClient(create_app(settings)) as browser:
        assert browser.get("/api/health").status_code == 200
        form = browser.get("/")
        assert form.status_code == 401 and 'name="token"' in form.text
        assert browser.get("/", params={"token": admin_token}).status_code == 200
        assert browser.get("/api/me").json()["role"] == "admin"
        assert browser.get("/static/app.js").status_code == 404


def test_every_element_the_modules_look_up_is_in_the_page():
    """``$("id")`` in app.js and ``$(root, "#id")`` in admin.js name elements of index.html."""
    html = (FRONTEND / "index.html").read_text()
    ids = set(re.findall(r'\bid="([\w-]+)"', html))
    wanted = set(re.findall(r'\$\("([\w-]+)"\)', (FRONTEND / "app.js").read_text()))
    wanted |= set(re.findall(r'\$\(\w+(?:\.\w+)?, "#([\w-]+)', (FRONTEND / "admin.js").read_text()))
    assert {"grid", "admin", "new-run", "link-url", "labelers"} <= wanted
    assert wanted <= ids, wanted - ids


def test_the_page_shows_every_key_and_hides_the_admin_forms_until_signed_in_as_admin():
    html = (FRONTEND / "index.html").read_text()
    keys = html[html.index('class="keys"') : html.index("</aside>")]
    for key in ("←", "→", "a</kbd> accept", "r</kbd> reject", "space", "u</kbd> undo"):
        assert key in keys
    for key in ("o</kbd> 3D replay", "Enter</kbd> submit", "Esc</kbd> back"):
        assert key in keys
    assert '<section id="admin" class="admin" aria-labelledby="admin-title" hidden>' in html
    # Every form control of the page has a <label for=...>, or sits inside its label.
    controls = set(re.findall(r'<(?:input|select)[^>]*\bid="([\w-]+)"', html))
    labelled = set(re.findall(r'<label[^>]*\bfor="([\w-]+)"', html))
    wrapped = set(re.findall(r'<label[^>]*>\s*<input[^>]*\bid="([\w-]+)"', html))
    assert wrapped == {"run-render"}
    assert controls - wrapped <= labelled, controls - wrapped - labelled
