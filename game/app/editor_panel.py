"""The editor's arcade.gui widgets: the toolbar and the properties panel.

The panel shows the rows (:class:`game.app.editor_model.Field`) of the selection, or of the level
when nothing is selected. A number or text field is applied when Enter is pressed or the field
loses the focus (Esc puts the shown value back); a choice is a button that steps to the next
option. The panel only reports what was typed or clicked; the editor makes the change.
"""

from __future__ import annotations

from collections.abc import Callable

import arcade
from pyglet.event import EVENT_HANDLED

from game.app.editor_model import Field
from game.app.gui import gui
from game.app.hud import DIM, FONT, TEXT

UIAnchorLayout, UIBoxLayout, UIFlatButton, UIInputText = (gui.UIAnchorLayout, gui.UIBoxLayout, gui.UIFlatButton,
                                                            gui.UIInputText)
UIKeyPressEvent, UILabel, UIManager, UIMessageBox = gui.UIKeyPressEvent, gui.UILabel, gui.UIManager, gui.UIMessageBox
UITextInputEvent, bind = gui.UITextInputEvent, gui.bind

PANEL_PX = 280  # width of the properties panel, on the right
TOOLBAR_PX = 40  # height of the toolbar, at the top
ROW_PX = 24
LABEL_PX = 118
CONTROL_PX = 136
PANEL_BACK = (24, 26, 31, 240)
BAND_BACK = (14, 15, 18, 245)

Style = UIFlatButton.UIStyle
BUTTON_STYLE = {
    "normal": Style(font_size=10, font_name=FONT, bg=(44, 48, 58, 255)),
    "hover": Style(font_size=10, font_name=FONT, bg=(60, 66, 80, 255), border=(120, 126, 140, 255), border_width=1),
    "press": Style(font_size=10, font_name=FONT, font_color=(20, 22, 26, 255), bg=(220, 224, 230, 255)),
    "disabled": Style(font_size=10, font_name=FONT, font_color=(120, 120, 120, 255), bg=(36, 38, 44, 255)),
}
ACTIVE_STYLE = {state: Style(font_size=10, font_name=FONT, font_color=(20, 22, 26, 255), bg=(255, 214, 90, 255))
                for state in ("normal", "hover", "press", "disabled")}
FIELD_STYLE = {
    "normal": UIInputText.UIStyle(bg=(36, 39, 46, 255), border=(70, 74, 84, 255), border_width=1),
    "hover": UIInputText.UIStyle(bg=(40, 44, 52, 255), border=(140, 146, 160, 255), border_width=1),
    "press": UIInputText.UIStyle(bg=(40, 44, 52, 255), border=(255, 214, 90, 255), border_width=1),
    "disabled": UIInputText.UIStyle(bg=(30, 32, 36, 255), border=(50, 52, 58, 255), border_width=1),
    "invalid": UIInputText.UIStyle(bg=(90, 30, 30, 255), border=(240, 70, 60, 255), border_width=2),
}


def button(text: str, width: float, on_click: Callable[[], None], height: float = 28) -> UIFlatButton:
    b = UIFlatButton(text=text, width=width, height=height, style=BUTTON_STYLE)
    b.on_click = lambda _event: on_click()
    return b


class FieldInput(UIInputText):
    """A text field of the panel: applied on Enter or when it loses the focus."""

    def __init__(self, field: Field, on_commit: Callable[[FieldInput], None]):
        super().__init__(text=field.text, width=CONTROL_PX, height=ROW_PX, font_name=FONT, font_size=10,
                         text_color=TEXT, caret_color=TEXT, style=FIELD_STYLE)
        self.field = field
        self.shown = field.text
        self.on_commit = on_commit
        bind(self, "_active", FieldInput._active_changed)

    def show(self, field: Field) -> None:
        """Show a new value (not while the user is typing in this field)."""
        self.field = field
        if not self.active and field.text != self.shown:
            self.shown = field.text
            self.text = field.text
            self.invalid = False

    def _active_changed(self) -> None:
        if self._active:  # select it all, so that typing replaces the value
            self.caret.mark = 0
            self.caret.position = len(self.text)
        elif self.text != self.shown:  # Enter, a click elsewhere, another field taking the focus
            self.on_commit(self)

    def on_event(self, event) -> bool | None:
        if self.active:
            enter = (isinstance(event, UITextInputEvent) and event.text in ("\r", "\n")) or (
                isinstance(event, UIKeyPressEvent) and event.symbol in (arcade.key.ENTER, arcade.key.NUM_ENTER))
            if enter:
                self.deactivate()
                return EVENT_HANDLED
            if isinstance(event, UIKeyPressEvent) and event.symbol == arcade.key.ESCAPE:
                self.text = self.shown
                self.invalid = False
                self.deactivate()
                return EVENT_HANDLED
        return super().on_event(event)


class Panel:
    """The properties panel: a title and one row per Field."""

    def __init__(self, root: UIAnchorLayout, on_commit: Callable[[Field, str], bool],
                 on_cycle: Callable[[Field], None]):
        self.on_commit = on_commit
        self.on_cycle = on_cycle
        self.box = UIBoxLayout(vertical=True, align="left", space_between=4)
        root.add(self.box, anchor_x="right", anchor_y="top", align_x=-10, align_y=-(TOOLBAR_PX + 10))
        self.title = UILabel(text="", font_name=FONT, font_size=12, bold=True, text_color=TEXT,
                             width=PANEL_PX - 20)
        self.hint = UILabel(text="", font_name=FONT, font_size=9, text_color=DIM, width=PANEL_PX - 20,
                            multiline=True, height=28)
        self.signature: tuple = ()
        self.inputs: dict[str, FieldInput] = {}
        self.buttons: dict[str, UIFlatButton] = {}
        self.fields: dict[str, Field] = {}

    @property
    def typing(self) -> bool:
        return any(f.active for f in self.inputs.values())

    def finish_typing(self) -> None:
        """Apply the field being typed in, if any."""
        for f in list(self.inputs.values()):
            if f.active:
                f.deactivate()

    def show(self, title: str, hint: str, fields: list[Field]) -> None:
        """Show ``fields``; the rows are made anew only when the set of rows changes."""
        signature = tuple((f.key, f.kind, f.label) for f in fields)
        self.fields = {f.key: f for f in fields}
        if signature != self.signature:
            self.finish_typing()
            self.signature = signature
            self._build(title, hint, fields)
            return
        if self.title.text != title:
            self.title.text = title
        if self.hint.text != hint:
            self.hint.text = hint
        for f in fields:
            if f.key in self.inputs:
                self.inputs[f.key].show(f)
            elif f.key in self.buttons:
                text = f.text if f.kind == "choice" else f"{f.text}"
                if self.buttons[f.key].text != text:
                    self.buttons[f.key].text = text

    def _build(self, title: str, hint: str, fields: list[Field]) -> None:
        self.box.clear()
        self.inputs, self.buttons = {}, {}
        self.title.text = title
        self.hint.text = hint
        self.box.add(self.title)
        self.box.add(self.hint)
        for f in fields:
            row = UIBoxLayout(vertical=False, space_between=6)
            row.add(UILabel(text=f.label, font_name=FONT, font_size=10, text_color=DIM, width=LABEL_PX,
                            size_hint=None))
            if f.kind == "choice":
                control = button(f.text, CONTROL_PX, lambda key=f.key: self.on_cycle(self.fields[key]), ROW_PX)
                self.buttons[f.key] = control
            elif f.kind == "info":
                control = UILabel(text=f.text, font_name=FONT, font_size=10, text_color=TEXT, width=CONTROL_PX,
                                  size_hint=None)
            else:
                control = FieldInput(f, self._commit)
                self.inputs[f.key] = control
            row.add(control)
            self.box.add(row)

    def _commit(self, widget: FieldInput) -> None:
        ok = self.on_commit(widget.field, widget.text)
        widget.invalid = not ok
        if ok:
            widget.shown = widget.text


class Toolbar:
    """The tool buttons and the commands (undo, redo, snap, save, play) along the top."""

    def __init__(self, root: UIAnchorLayout, tools, on_tool: Callable[[str], None],
                 commands: list[tuple[str, str, Callable[[], None]]]):
        self.box = UIBoxLayout(vertical=False, space_between=4)
        root.add(self.box, anchor_x="left", anchor_y="top", align_x=6, align_y=-6)
        self.tool_buttons: dict[str, UIFlatButton] = {}
        for name, key, label in tools:
            b = button(f"{key} {label}", 70, lambda name=name: on_tool(name))
            self.tool_buttons[name] = b
            self.box.add(b)
        self.box.add(UILabel(text="", width=8))
        self.command_buttons: dict[str, UIFlatButton] = {}
        for name, label, action in commands:
            b = button(label, 64, action)
            self.command_buttons[name] = b
            self.box.add(b)

    def show(self, tool: str, labels: dict[str, str], enabled: dict[str, bool] | None = None) -> None:
        for name, b in self.tool_buttons.items():
            style = ACTIVE_STYLE if name == tool else BUTTON_STYLE
            if b.style is not style:
                b.style = style
                b.trigger_render()
        for name, text in labels.items():
            b = self.command_buttons[name]
            if b.text != text:
                b.text = text
        for name, on in (enabled or {}).items():
            b = self.command_buttons[name]
            if b.disabled == on:
                b.disabled = not on


class EditorUIManager(UIManager):
    """A UIManager that lays its widgets out again only when one of them has changed.

    arcade lays the whole widget tree out before every frame, which costs the editor's
    hundred-odd widgets several milliseconds a frame; a widget that changes (text, style,
    children, the window's size) asks to be drawn again, and only then is the layout redone.
    """

    def execute_layout(self) -> None:
        if self._requires_render or any(w._requires_render for w in self.walk_widgets(layer=None)):
            super().execute_layout()


def make_ui(window) -> tuple[UIManager, UIAnchorLayout]:
    manager = EditorUIManager(window)
    root = manager.add(UIAnchorLayout())
    return manager, root
