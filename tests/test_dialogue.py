"""The simulated user of the dialogue benchmark (`lpmtool.experiments.dialogue`): the shortest description that
fits the intended object alone among the phrase's true matches, with the generator's margins, and the gold
constraints of what the user meant."""

from __future__ import annotations

from lpmtool.corpus.meaning import interpret
from lpmtool.corpus.resolve import View, matches
from lpmtool.experiments.dialogue import _gold, dialogue_table, user_answers
from lpmtool.language import parse_phrases


def _cup(i, color, y, x=0.1, volume=1e-4, region=None):
    region = region or ("left" if y > 1 / 6 else "right" if y < -1 / 6 else "center")
    return View(i, color=color, geometry="cylinder", label="cup", region=region, position=(x, y, 0.05), volume=volume)


VIEWS = [_cup("o1", "white", 0.35), _cup("o2", "orange", -0.35), _cup("o3", "white", 0.0),
         View("o9", color="red", geometry="cuboid", label="cube", region="center", position=(0.2, 0.05, 0.02),
              volume=1e-4)]


def _the_cup():
    return interpret(parse_phrases("pick up the cup"))["/0/2"]


def test_the_shortest_answer_comes_first_and_fits_the_object_alone():
    cup = _the_cup()
    for intended in ("o1", "o2", "o3"):
        answers = user_answers(cup, intended, VIEWS, table_width=1.0)
        assert answers, intended
        lengths = [len(text.split()) for text, _ in answers]
        assert lengths == sorted(lengths)
        for _, description in answers:
            assert [v.id for v in matches(description, VIEWS)] == [intended]
    assert user_answers(cup, "o1", VIEWS, 1.0)[0][0] == "the leftmost"
    assert user_answers(cup, "o2", VIEWS, 1.0)[0][0] == "the rightmost"
    texts = [t for t, _ in user_answers(cup, "o3", VIEWS, 1.0)]
    assert "the white one" not in texts  # two white cups: the colour alone does not say which
    assert "the one in the middle" in texts


def test_a_superlative_needs_its_margin():
    close = [_cup("o1", "white", 0.02), _cup("o2", "white", 0.0), _cup("o3", "white", -0.3)]
    texts = [t for t, _ in user_answers(_the_cup(), "o1", close, 1.0)]
    assert "the leftmost" not in texts  # 2 cm ahead of o2: within perception's noise


def test_gold_is_what_the_user_meant():
    phrases = parse_phrases("put the red cube in the cup")
    meanings = interpret(phrases)
    cup = meanings["/0/2/1"]
    text, meant = user_answers(cup, "o2", VIEWS, 1.0)[0]
    assert _gold(meanings["/"], VIEWS, cup, meant) == ["constraint:place(o9,in,o2)"]


def test_the_table_reports_both_kinds():
    table = dialogue_table({"ambiguous": {"n": 200, "success": 0.96, "questions_per_instruction": 1.05},
                            "unambiguous": {"n": 200, "success": 0.9, "needless_questions": 0.01}})
    assert "| ambiguous (simulated user answers) | 200 | 96.0% | 1.05 | |" in table
    assert "| unambiguous | 200 | 90.0% | | 1.0% |" in table


def test_the_middle_one_of_three_alike_cups_is_told_apart_by_its_place_in_the_row():
    row = [_cup("o1", "white", 0.0, region="center"), _cup("o2", "white", 0.25, region="center"),
           _cup("o3", "white", -0.25, region="center")]
    answers = user_answers(_the_cup(), "o1", row, 1.0)  # not an extreme, one colour, one region
    assert [t for t, _ in answers] == ["the second one from the left"]
    assert [v.id for v in matches(answers[0][1], row)] == ["o1"]
    # within perception's noise of a neighbour, no place in the row is said
    close = [_cup("o1", "white", 0.0), _cup("o2", "white", 0.03), _cup("o3", "white", -0.25)]
    assert all("from the" not in t for t, _ in user_answers(_the_cup(), "o1", close, 1.0))


def test_a_cup_with_no_clear_place_is_told_apart_by_a_landmark_the_user_can_name():
    from lpmtool.experiments.dialogue import _gold_fixed

    row = [_cup("o1", "white", 0.0, region="center"), _cup("o2", "white", 0.03, x=0.45, region="center"),
           _cup("o3", "white", -0.25, region="center")]
    assert user_answers(_the_cup(), "o1", row, 1.0) == []
    ball = View("o5", color="white", geometry="sphere", label="soccer_ball", region="center",
                position=(0.2, 0.0, 0.1), volume=1e-3)
    answers = user_answers(_the_cup(), "o1", [*row, ball], 1.0)
    assert answers[0][0] == "the one near the soccer ball"
    assert [v.id for v in matches(answers[0][1], [*row, ball])] == ["o1"]
    meanings = interpret(parse_phrases("pick up the cup"))
    assert _gold_fixed(meanings["/"], row, meanings["/0/2"], row[1]) == ["constraint:pick(o2)"]
